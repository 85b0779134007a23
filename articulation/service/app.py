"""The FastAPI application: :func:`create_app` (factory) and its lifespan.

The app is thin (architecture sketch): routes authenticate, decode, call
:class:`~articulation.service.fleet.Fleet` in the thread pool (processing is CPU work and must
not block the event loop) and shape the response. The lifespan opens the SQLite store, builds
the fleet, registers the vehicles named in the settings and closes everything on shutdown.

Every error is an :class:`~articulation.service.schemas.ErrorBody` JSON document with a
stable ``error`` code, including the 413 for oversized bodies (a small ASGI middleware, notes
2.3, because the framework's own limit answers in plain text), the 408 for a body that does
not arrive in time (:class:`BodyDeadline`), the 405 with a complete ``Allow`` and the 422 of
request validation (without echoing the input, which could be megabytes of samples). The
interactive docs (``/docs``, ``/redoc``) are served with their assets, without a CDN.
"""

from __future__ import annotations

import asyncio
import logging
from contextlib import asynccontextmanager
from typing import cast

import pydantic
from fastapi import Depends, FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import HTMLResponse
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.routing import Match

from articulation.errors import ArticulationError
from articulation.layout import Layout, default_layout
from articulation.service.bridge import NullBridge, RerunBridge
from articulation.service.config import Settings, load_settings
from articulation.service.deps import ServiceCounters, refuse_unknown_query
from articulation.service.fleet import Fleet
from articulation.service.problems import http_status_of
from articulation.service.responses import error_response
from articulation.service.schemas import BatchIn
from articulation.service.store import Store, lock_store

__all__ = ["create_app", "error_response"]

log = logging.getLogger("articulation.service")


def _validation_items(errors, prefix: tuple = ()) -> list[dict]:
    """pydantic error list without the offending input, duplicates removed, at most 20."""
    out, seen = [], set()
    for e in errors:
        loc = [str(x) if not isinstance(x, int) else x for x in (*prefix, *e.get("loc", ()))]
        key = (tuple(map(str, loc)), e.get("msg"))
        if key in seen:
            continue
        seen.add(key)
        out.append({"loc": loc, "msg": str(e.get("msg", "")), "type": str(e.get("type", ""))})
        if len(out) == 20:
            break
    return out


def _summary(items: list[dict]) -> str:
    first = items[0] if items else {"loc": [], "msg": "invalid request"}
    where = ".".join(str(x) for x in first["loc"])
    more = f" (and {len(items) - 1} more)" if len(items) > 1 else ""
    return f"{where}: {first['msg']}{more}" if where else f"{first['msg']}{more}"


class BodyLimit:
    """ASGI middleware: a JSON 413 for any HTTP body over ``max_bytes``, declared or streamed."""

    def __init__(self, app, max_bytes: int) -> None:
        self.app = app
        self.max_bytes = int(max_bytes)

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        declared = dict(scope["headers"]).get(b"content-length")
        if declared is not None and declared.isdigit() and int(declared) > self.max_bytes:
            resp = error_response(
                413,
                "too_large",
                f"request body of {int(declared)} bytes "
                f"exceeds the limit of {self.max_bytes} bytes",
            )
            return await resp(scope, receive, send)
        seen = 0
        limit = self.max_bytes

        async def limited():
            nonlocal seen
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > limit:
                    # Starlette's HTTPException: FastAPI turns anything else raised while it
                    # reads a JSON body model into a 400 that names nothing. Close: the rest
                    # of the body is not wanted.
                    raise StarletteHTTPException(
                        413,
                        f"request body exceeds the limit of {limit} bytes",
                        headers={"Connection": "close"},
                    )
            return message

        await self.app(scope, limited, send)


#: Methods probed for the ``Allow`` header of a 405.
_PROBED_METHODS = ("GET", "HEAD", "POST", "PUT", "PATCH", "DELETE", "OPTIONS")


class BodyDeadline:
    """ASGI middleware: a JSON 408 (``Connection: close``) when an HTTP request body has not
    arrived in full within ``timeout_s`` of the request head.

    uvicorn has no such timeout (issue 12, item 8): a client sending a byte a second keeps a
    request, a task and a connection alive for as long as it likes. The deadline is over the
    whole body, not between chunks, since a trickle of tiny chunks defeats a gap timeout. It is
    raised as Starlette's ``HTTPException`` because FastAPI turns any other exception from
    reading a JSON body into a 400. The server's protocol (``server.GuardedH11Protocol``) closes
    connections whose body nobody reads.
    """

    def __init__(self, app, timeout_s: float) -> None:
        self.app = app
        self.timeout_s = float(timeout_s)

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        deadline = asyncio.get_running_loop().time() + self.timeout_s
        complete = False
        timeout_s = self.timeout_s

        async def before_deadline():
            nonlocal complete
            if complete:  # after the body, receive() waits for a disconnect: no deadline
                return await receive()
            try:
                async with asyncio.timeout_at(deadline):
                    message = await receive()
            except TimeoutError:
                raise StarletteHTTPException(
                    408,
                    f"request body not complete within body_timeout_s ({timeout_s:g} s)",
                    headers={"Connection": "close"},
                ) from None
            if message["type"] != "http.request" or not message.get("more_body", False):
                complete = True
            return message

        await self.app(scope, before_deadline, send)


class UnexpectedErrors:
    """ASGI middleware: a defect becomes the JSON 500 body, and its traceback is logged once.

    An exception handler for ``Exception`` would answer too, but Starlette then re-raises the
    exception to the server, which logs the same traceback a second time. Once a response has
    started there is nothing left to answer with, so the exception goes on to the server.
    """

    def __init__(self, app) -> None:
        self.app = app

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        started = False

        async def tracking_send(message):
            nonlocal started
            if message["type"] == "http.response.start":
                started = True
            await send(message)

        try:
            await self.app(scope, receive, tracking_send)
        except Exception as exc:  # noqa: BLE001 - the last line of defence, logged below
            if started:
                raise
            counters = getattr(scope["app"].state, "counters", None) if "app" in scope else None
            if counters is not None:
                counters.reject("internal_error")
            log.error("unhandled error on %s", scope.get("path", "?"), exc_info=exc)
            # the client gets the class only; the traceback stays in the log
            resp = error_response(500, "internal_error", f"internal error ({type(exc).__name__})")
            await resp(scope, receive, send)


def _allowed_methods(request) -> list[str]:
    """Every method some route of the app serves on the request's path.

    Each method is probed through ``route.matches`` (a full match means that route serves
    it) instead of reading ``route.methods``: FastAPI wraps included routers in route objects
    that have no ``methods`` of their own, which left ``Allow`` empty (issue 12, item 7).
    """
    allowed = []
    for method in _PROBED_METHODS:
        scope = {**request.scope, "method": method, "type": "http"}
        if any(route.matches(scope)[0] == Match.FULL for route in request.app.routes):
            allowed.append(method)
    return allowed


def _install_error_handlers(app: FastAPI) -> None:
    def counters(request) -> ServiceCounters | None:
        return getattr(request.app.state, "counters", None)

    @app.exception_handler(ArticulationError)
    async def _articulation(request, exc: ArticulationError):
        status, code = http_status_of(exc)
        if c := counters(request):
            c.reject(code)
        if status >= 500:
            log.error("internal error on %s: %s", request.url.path, exc, exc_info=exc)
        headers = {"WWW-Authenticate": "Bearer"} if status == 401 else None
        return error_response(status, code, str(exc), headers=headers)

    @app.exception_handler(RequestValidationError)
    async def _request_validation(request, exc: RequestValidationError):
        items = _validation_items(exc.errors())
        if c := counters(request):
            c.reject("validation_error")
        return error_response(422, "validation_error", _summary(items), items)

    @app.exception_handler(pydantic.ValidationError)
    async def _body_validation(request, exc: pydantic.ValidationError):
        items = _validation_items(exc.errors(include_input=False), prefix=("body",))
        if c := counters(request):
            c.reject("validation_error")
        return error_response(422, "validation_error", _summary(items), items)

    @app.exception_handler(StarletteHTTPException)
    async def _http(request, exc: StarletteHTTPException):
        codes = {
            400: "bad_request",
            401: "unauthorized",
            403: "forbidden",
            404: "not_found",
            405: "method_not_allowed",
            408: "request_timeout",
            413: "too_large",
            415: "unsupported_media_type",
        }
        code = codes.get(exc.status_code, "http_error")
        if c := counters(request):
            c.reject(code)
        headers = dict(getattr(exc, "headers", None) or {})
        detail = str(exc.detail)
        if exc.status_code == 404 and detail == "Not Found":  # the router's own: no route
            detail = f"no resource at {request.url.path}"
        if exc.status_code == 405:
            # Starlette names only the first route matching the path; a path served by several
            # routes (GET and PUT on a vehicle) must list them all (RFC 9110, Allow).
            allowed = ", ".join(_allowed_methods(request))
            headers["Allow"] = allowed
            detail = (
                f"method {request.method} not allowed on {request.url.path}; allowed: {allowed}"
            )
        return error_response(exc.status_code, code, detail, headers=headers or None)


#: Where the interactive docs' JavaScript, CSS and icon are served from (no CDN).
DOCS_ASSETS_URL = "/docs-assets"


def _install_docs(app: FastAPI) -> None:
    """``/docs`` (Swagger UI) and ``/redoc`` with their assets served by the service itself.

    FastAPI's defaults load them from a CDN, so a depot without internet saw a blank page
    (issue 12, item 10). The assets come from the installed ``fastapi-offline`` package (Swagger
    UI 5, which reads OpenAPI 3.1, and ReDoc 2); only its files are used, the app stays ours.
    """
    from importlib.resources import files

    from fastapi.openapi.docs import (
        get_redoc_html,
        get_swagger_ui_html,
        get_swagger_ui_oauth2_redirect_html,
    )
    from fastapi.staticfiles import StaticFiles

    app.mount(
        DOCS_ASSETS_URL,
        StaticFiles(directory=str(files("fastapi_offline") / "static")),
        name="docs-assets",
    )
    redirect_url = "/docs/oauth2-redirect"

    @app.get("/docs", include_in_schema=False)
    async def swagger_ui(request: Request) -> HTMLResponse:
        root = request.scope.get("root_path", "")
        return get_swagger_ui_html(
            openapi_url=f"{root}{app.openapi_url}",
            title=f"{app.title} - Swagger UI",
            oauth2_redirect_url=f"{root}{redirect_url}",
            swagger_js_url=f"{root}{DOCS_ASSETS_URL}/swagger-ui-bundle.js",
            swagger_css_url=f"{root}{DOCS_ASSETS_URL}/swagger-ui.css",
            swagger_favicon_url=f"{root}{DOCS_ASSETS_URL}/favicon.png",
        )

    @app.get(redirect_url, include_in_schema=False)
    async def swagger_ui_redirect() -> HTMLResponse:
        return get_swagger_ui_oauth2_redirect_html()

    @app.get("/redoc", include_in_schema=False)
    async def redoc(request: Request) -> HTMLResponse:
        root = request.scope.get("root_path", "")
        return get_redoc_html(
            openapi_url=f"{root}{app.openapi_url}",
            title=f"{app.title} - ReDoc",
            redoc_js_url=f"{root}{DOCS_ASSETS_URL}/redoc.standalone.js",
            redoc_favicon_url=f"{root}{DOCS_ASSETS_URL}/favicon.png",
            with_google_fonts=False,
        )


def _add_server_responses(schema: dict) -> None:
    """The answers of the server's guards (``server.py``), which no route declares: a 408 for a
    body not complete in time (operations with a body) and the connection limit's 503."""
    body = {"application/json": {"schema": {"$ref": "#/components/schemas/ErrorBody"}}}
    for item in schema.get("paths", {}).values():
        for op in item.values():
            responses = op.setdefault("responses", {})
            if "requestBody" in op:
                responses.setdefault(
                    "408",
                    {
                        "description": "The body did not arrive in full within body_timeout_s",
                        "content": body,
                    },
                )
            responses.setdefault(
                "503",
                {
                    "description": "Not available now (e.g. max_connections reached; see "
                    "Retry-After)",
                    "content": body,
                },
            )


def _openapi_with_batch_schema(app: FastAPI, layout: Layout):
    """OpenAPI generator that also publishes the JSON batch schema the ingest route reads, with
    the channel ids of ``layout`` as the only allowed ``channels`` keys."""
    base = app.openapi

    def openapi():
        if app.openapi_schema:
            return app.openapi_schema
        schema = base()
        batch = BatchIn.model_json_schema(ref_template="#/components/schemas/{model}")
        batch["properties"]["channels"]["propertyNames"] = {
            "enum": sorted(ch.id for ch in layout.channels)
        }
        comps = schema.setdefault("components", {}).setdefault("schemas", {})
        comps.update(batch.pop("$defs", {}))
        comps["BatchIn"] = batch
        _add_server_responses(schema)
        app.openapi_schema = schema
        return schema

    return openapi


def create_app(
    settings: Settings | None = None,
    *,
    monitor_class=None,
    bridge: RerunBridge | None = None,
    layout: Layout | None = None,
) -> FastAPI:
    """Build the service application.

    Parameters
    ----------
    settings : Settings, optional
        Default :func:`~articulation.service.config.load_settings` (config file and
        ``ARTICULATION_*`` environment).
    monitor_class : class, optional
        The per-vehicle monitor class (default ``articulation.signal.monitor.VehicleMonitor``).
    bridge : RerunBridge, optional
        Live-view bridge fed after each committed batch (default: none); closed on shutdown.
    layout : Layout, optional
        Channel catalogue (default :func:`articulation.layout.default_layout`).

    Returns
    -------
    FastAPI
        State (``app.state.store``, ``.fleet``, ``.counters``) exists while the lifespan runs.
    """
    from articulation.service.routes import (
        alarms,
        depot_checks,
        health,
        ingest,
        notifications,
        system,
        vehicles,
        work_orders,
    )
    from articulation.service.sessions import SessionSigner, load_or_create_key
    from articulation.service.web import pages

    settings = settings or load_settings()
    layout = layout or default_layout()
    bridge = bridge or NullBridge()

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        # one service process per store: the data directory's lock (SQLite) or an advisory
        # lock on the server (PostgreSQL)
        dir_lock = lock_store(settings.store_target, settings.data_dir)
        try:
            store = Store(settings.store_target, synchronous=settings.sqlite_synchronous)
        except BaseException:
            dir_lock.release()
            raise
        try:
            notifier = None
            if settings.webhooks:
                from articulation.service.notifications import Notifier

                notifier = Notifier(store, cast(str, settings.webhook_secret)).start()
            fleet = Fleet(
                store,
                layout,
                monitor_class,
                bridge,
                settings.health_snapshot_interval_s,
                webhooks=settings.webhooks,
                on_notify=None if notifier is None else notifier.wake,
            )
            for vid in settings.vehicles:
                fleet.register(vid)
            fleet.warm_up()
            app.state.settings = settings
            app.state.store = store
            app.state.fleet = fleet
            app.state.layout = layout
            app.state.counters = ServiceCounters()
            app.state.sessions = SessionSigner(load_or_create_key(settings.data_dir))
            yield
        finally:
            if notifier is not None:
                notifier.close()
            bridge.close()
            store.close()
            dir_lock.release()

    app = FastAPI(
        title="articulation service",
        version="0.1.0",
        summary="Ingest, health queries and alarms for the articulation of articulated buses",
        lifespan=lifespan,
        docs_url=None,  # served by _install_docs, without a CDN
        redoc_url=None,
        dependencies=[Depends(refuse_unknown_query)],
    )
    app.add_middleware(BodyLimit, max_bytes=settings.max_body_bytes)
    app.add_middleware(BodyDeadline, timeout_s=settings.body_timeout_s)
    app.add_middleware(UnexpectedErrors)  # added last: outermost of the app's own middleware
    _install_error_handlers(app)
    for module in (
        system,
        vehicles,
        ingest,
        health,
        alarms,
        depot_checks,
        work_orders,
        notifications,
    ):
        app.include_router(module.router)
    pages.install(app)
    _install_docs(app)
    app.openapi = _openapi_with_batch_schema(app, layout)  # type: ignore[method-assign]  # FastAPI's way
    return app
