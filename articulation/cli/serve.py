"""``articulation serve``: the HTTP service under uvicorn, optionally with the Rerun live view
(a failure of the app's start-up is raised after uvicorn stopped, :func:`serve_app`, so that it
is one line as well)."""

from __future__ import annotations

import argparse
import logging
import os
import sys

import uvicorn

from articulation.cli.ports import check_free, listen
from articulation.errors import ConfigError
from articulation.service.admin import preflight
from articulation.service.app import create_app
from articulation.service.config import load_settings
from articulation.service.server import uvicorn_config


def execute(args: argparse.Namespace) -> int:
    """Serve until Ctrl-C or SIGTERM."""
    settings = load_settings(
        config_file=args.config,
        host=args.host,
        port=args.port,
        data_dir=args.data_dir,
        store=args.store,
    )
    # Bound before anything starts or prints, and handed to uvicorn: a port in use is one
    # line, and no other process can take the port in between.
    sock = listen(settings.host, settings.port)
    bridge = None
    try:
        # an unusable data directory or an unreachable PostgreSQL: one line, before the viewer
        preflight(settings)
        bridge = _serve_bridge(args, settings)
        port = sock.getsockname()[1]
        # The store is printed (a URL without its password) so an operator knows where tokens
        # must be created.
        banner = f"articulation serve: http://{settings.host}:{port}  store {settings.store_label}"
        serve_app(create_app(settings, bridge=bridge), settings, sock, banner=banner)
    finally:
        sock.close()
        if bridge is not None:
            bridge.close()  # idempotent; the app's shutdown closes it too, a failed start not
    return 0


def _serve_bridge(args: argparse.Namespace, settings):
    """The Rerun live-view bridge of ``serve`` (None without a ``--rerun-*`` flag)."""
    if not (args.rerun_save or args.rerun_connect or args.rerun_serve):
        return None
    os.environ.setdefault("CI", "1")  # Rerun's analytics off (research notes 1.9)
    from articulation.dashboards.live import (  # imports rerun: after CI is set, when asked
        GrpcViewer,
        RerunLive,
        RrdDirectory,
        ServeWebViewer,
        SinkSpec,
    )

    sinks: list[SinkSpec] = []
    if args.rerun_save:
        sinks.append(RrdDirectory(args.rerun_save))
    if args.rerun_connect:
        sinks.append(GrpcViewer(args.rerun_connect))
    if args.rerun_serve:
        grpc_port, web_port = args.rerun_serve
        check_free("127.0.0.1", grpc_port, "--rerun-serve gRPC port")
        check_free("127.0.0.1", web_port, "--rerun-serve web port")
        sinks.append(ServeWebViewer(grpc_port=grpc_port, web_port=web_port))
    bridge = RerunLive(sinks if len(sinks) > 1 else sinks[0], maxsize=settings.bridge_queue_size)
    if bridge.viewer_url:
        if not bridge.wait_ready(15.0):
            bridge.close()
            raise ConfigError(
                f"the Rerun web viewer did not start on 127.0.0.1 ports "
                f"{args.rerun_serve[0]},{args.rerun_serve[1]} within 15 s"
            )
        print(f"articulation serve: Rerun viewer {bridge.viewer_url}", file=sys.stderr, flush=True)
    return bridge


class _StartupGuard:
    """ASGI wrapper of the served app: prints the banner once the app has started, and keeps a
    start-up failure of its lifespan (a data directory that became unusable, say) so that
    :func:`serve_app` raises it after uvicorn stopped, instead of uvicorn logging its
    traceback."""

    def __init__(self, app, banner: str) -> None:
        self.app = app
        self.banner = banner
        self.error: BaseException | None = None

    async def __call__(self, scope, receive, send):
        if scope["type"] != "lifespan":
            return await self.app(scope, receive, send)

        async def guarded_send(message):
            if message["type"] == "lifespan.startup.failed":
                message = {**message, "message": ""}  # the traceback text; raised by serve_app
            elif message["type"] == "lifespan.startup.complete":
                print(self.banner, file=sys.stderr, flush=True)
            await send(message)

        try:
            await self.app(scope, receive, guarded_send)
        except BaseException as exc:
            self.error = exc
            raise

    def filter(self, record) -> bool:
        """Logging filter: drop uvicorn's own start-up failure line when the error is kept."""
        return not (
            self.error is not None and record.getMessage().startswith("Application startup failed")
        )


def serve_app(app, settings, sock, *, banner: str) -> None:
    """Run ``app`` under uvicorn on the listening socket ``sock`` until Ctrl-C or SIGTERM.

    Server options (timeouts, connection limits) come from ``service.server.uvicorn_config``,
    shared with the demo and the tests. ``banner`` goes to stderr once the app has started; an
    exception of the app's start-up is raised here, after uvicorn stopped.
    """
    guard = _StartupGuard(app, banner)
    config = uvicorn_config(guard, settings, port=sock.getsockname()[1])
    server = uvicorn.Server(config)
    log = logging.getLogger("uvicorn.error")
    log.addFilter(guard)
    try:
        server.run(sockets=[sock])
    except SystemExit:  # uvicorn exits on a failed start-up: report the cause instead
        if guard.error is None:
            raise
    finally:
        log.removeFilter(guard)
    if guard.error is not None:
        raise guard.error
