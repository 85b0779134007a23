"""The Rerun live view: monitor updates -> one recording per vehicle, off the request path.

Issue 5, "Rerun live view": every batch the monitor processes
(:class:`articulation.signal.monitor.MonitorUpdate`) is logged with ``send_columns`` on a
``vehicle_time`` timeline (integer nanoseconds of the vehicle clock), into one recording per
vehicle, with the blueprint of :mod:`articulation.dashboards.blueprints`. A viewer that is slow
or absent must never fail or slow ingest, so :class:`RerunLive` puts updates on a bounded queue
(``submit`` never blocks: a full queue drops and counts) and one worker thread does all the Rerun
work, catching and counting every exception.

Layers, pure first: :mod:`articulation.dashboards.live_parts` turns updates into columns and
chunks and sends them to an explicit ``rr.RecordingStream`` (re-exported here); this module's
:class:`RerunLive` owns the recordings, the sinks, the queue and the worker.

Sinks (:class:`RrdDirectory`, :class:`GrpcViewer`, :class:`ServeWebViewer`; several at once tee):
a ``.rrd`` file per vehicle, a viewer's gRPC address, or a web viewer plus gRPC proxy served by
the ``rerun`` binary bound to 127.0.0.1 (``rr.serve_web_viewer`` and ``rr.serve_grpc`` bind
0.0.0.0, research notes 1.7 and 4.1). The binary is started directly, not through the console
script, so that stopping it stops the viewer (notes 1.1), with ``CI`` set in its environment,
which turns the viewer's analytics off (notes 1.9).
"""

from __future__ import annotations

import contextlib
import math
import os
import re
import socket
import subprocess
import time
import urllib.parse
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

from articulation.dashboards import entities as ent
from articulation.dashboards import top_view as tv
from articulation.dashboards.live_parts import (
    LiveParts,
    _rr,
    health_markdown,
    journal_rows,
    log_static,
    log_update,
    seconds_to_ns,
    state_components,
    top_view_frame,
    update_columns,
)
from articulation.errors import ConfigError
from articulation.layout import (
    Layout,
    default_layout,
)
from articulation.workers import QueueWorker

if TYPE_CHECKING:  # the live module stays cheap to import for the service
    from articulation.signal.reports import HealthReport, MonitorUpdate

__all__ = [
    "GrpcViewer",
    "LiveParts",
    "RerunLive",
    "RrdDirectory",
    "ServeWebViewer",
    "health_markdown",
    "journal_rows",
    "log_static",
    "log_update",
    "rerun_binary",
    "seconds_to_ns",
    "state_components",
    "top_view_frame",
    "update_columns",
]

# ------------------------------------------------------------------------------------------
# Sinks
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class RrdDirectory:
    """Save each vehicle's recording as ``<path>/<vehicle id>.rrd`` (FileSink, with footer).

    Parameters
    ----------
    path : str or Path
        Directory (created if missing).
    """

    path: str | Path


@dataclass(frozen=True, slots=True)
class GrpcViewer:
    """Stream to a running viewer or gRPC proxy.

    Parameters
    ----------
    url : str
        ``rerun+http://<host>:<port>/proxy``; the default is the viewer's default address on
        loopback.
    """

    url: str = "rerun+http://127.0.0.1:9876/proxy"

    def __post_init__(self) -> None:
        if not (isinstance(self.url, str) and re.match(r"^rerun(\+https?)?://", self.url)):
            raise ConfigError(
                f"gRPC url must start with rerun+http:// (or rerun://, "
                f"rerun+https://), was {self.url!r}"
            )


@dataclass(frozen=True, slots=True)
class ServeWebViewer:
    """Serve a web viewer and a gRPC proxy on 127.0.0.1 (the ``rerun`` binary, started here).

    Parameters
    ----------
    grpc_port : int
        Port of the gRPC proxy the recordings stream to (1..65535).
    web_port : int
        Port of the web viewer's HTTP server (1..65535).
    server_memory_limit : str
        Buffer of the proxy for late-joining viewers, e.g. ``"512MiB"``; the oldest data go
        first when it is full.
    """

    grpc_port: int = 9876
    web_port: int = 9090
    server_memory_limit: str = "512MiB"

    def __post_init__(self) -> None:
        for name in ("grpc_port", "web_port"):
            p = getattr(self, name)
            if not (isinstance(p, int) and 0 < p < 65536):
                raise ConfigError(f"ServeWebViewer.{name} must be a port in 1..65535, was {p!r}")
        if self.grpc_port == self.web_port:
            raise ConfigError(f"grpc_port and web_port must differ, both were {self.grpc_port}")

    @property
    def grpc_url(self) -> str:
        """Address the recordings stream to."""
        return f"rerun+http://127.0.0.1:{self.grpc_port}/proxy"

    @property
    def viewer_url(self) -> str:
        """Page to open in a browser: the web viewer, connected to the proxy."""
        return f"http://127.0.0.1:{self.web_port}/?url={urllib.parse.quote(self.grpc_url, safe='')}"


SinkSpec = RrdDirectory | GrpcViewer | ServeWebViewer


def rerun_binary() -> Path:
    """Path of the real ``rerun`` executable inside the ``rerun_cli`` package (notes 1.1)."""
    import rerun_cli

    return Path(rerun_cli.__file__).parent / "rerun"


def _die_with_parent() -> None:
    """In the served viewer's child, before exec: ask Linux to send it SIGTERM when the
    thread that started it ends, so that a parent killed without running its ``finally``
    (SIGKILL, a crash) never leaves the viewer holding its ports (issue 14, item 5). No-op
    where ``prctl`` is missing."""
    import ctypes
    import signal

    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, int(signal.SIGTERM))  # PR_SET_PDEATHSIG


def _safe_file_stem(vehicle_id: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]", "_", vehicle_id) or "_"


class RerunLive:
    """Bridge from monitor updates to Rerun, never blocking and never raising into the caller.

    Parameters
    ----------
    sink : sink spec or sequence of sink specs
        :class:`RrdDirectory`, :class:`GrpcViewer`, :class:`ServeWebViewer`, or several of them
        (every vehicle recording is teed to all of them).
    maxsize : int
        Capacity of the update queue (>= 1). When it is full, :meth:`submit` drops the update.
    window_s : float
        Rolling window of the blueprint's angle and pressure plots, s.
    layout : Layout, optional
        Member positions and damper geometry (default layout).
    geometry : TopViewGeometry, optional
        Dimensions of the top-view drawing.
    flush_timeout_s : float
        How long :meth:`close` lets each recording flush, s.
    send_every_s : float
        Updates of a vehicle are held and sent together (one ``send_columns`` per entity,
        :class:`LiveParts`) once the oldest held has waited this long, s (> 0): the viewer
        ingests a chunk per entity and send, not per entity and batch.
    max_samples_per_s : float
        Scalar samples a vehicle may send per second of wall time (> 0). More than that (a
        replay or a teach-in drive sent faster than real time, or a worker that fell behind)
        is thinned to the min-max envelope of each one-value series before it is sent, and
        the samples left out are counted (``decimated``), rather than the viewer falling
        behind; a full queue drops updates (``dropped``). Only what goes to the viewers is
        thinned: the files (:class:`RrdDirectory`, a recording stream of their own) get
        every sample.
    slow_every_s : float
        The slow series (every member's displacement estimate, wear indicator and limits; the
        state levels: one value per second or less) are sent at most this often, s (>= 0): they
        are 21 of a vehicle's ~36 entities, and the viewer's cost is per chunk. Their plots
        show the whole run, so a few seconds more do not show; 0 sends them with the rest.
        They go out in groups (one member's series, or the state levels) whose turns are
        spread evenly over the interval, so that no send carries all 21 at once (a burst the
        viewer ingests over several frames, issue 14 item 5). The top view's member points,
        legend and leader lines go out when the members' states change, and again at this
        interval (:meth:`LiveParts.send`).
    viewer_rate_hz : float
        Each one-value series faster than this (samples per second, > 0; ``math.inf``: no
        cap) goes to the viewers as its min-max envelope of about this many samples per
        second, peaks kept (the damper pressures at 1 kHz: 200 per second instead of 1 000,
        where a 60 s plot has a few hundred pixel columns). The viewer's ingest time grows
        with the rows it is sent; the files get every sample. Samples left out this way are
        counted as ``capped``, not as ``decimated`` (back-pressure).
    compact_on_close : bool
        At :meth:`close`, rewrite each saved ``.rrd`` with ``rerun rrd optimize`` (chunks of a
        live stream merged: a demo recording of 690 s went from 1,940 chunks to 79, in 1.5 s);
        a file it fails on is kept as it was and the failure counted.

    Notes
    -----
    Everything that can block (connecting a gRPC sink takes up to about 5 s when no viewer
    listens, measured) happens on the worker thread: the first update of a vehicle creates its
    recording (application id and recording id of :mod:`.entities`), sends the blueprint and
    the static styling, then every update goes out through :func:`log_update`.
    """

    def __init__(
        self,
        sink: SinkSpec | Sequence[SinkSpec],
        *,
        maxsize: int = 256,
        window_s: float = 60.0,
        layout: Layout | None = None,
        geometry: tv.TopViewGeometry | None = None,
        flush_timeout_s: float = 5.0,
        send_every_s: float = 0.5,
        max_samples_per_s: float = 10_000.0,
        slow_every_s: float = 5.0,
        viewer_rate_hz: float = 200.0,
        compact_on_close: bool = True,
    ) -> None:
        specs = tuple(sink) if isinstance(sink, list | tuple) else (sink,)
        if not specs:
            raise ConfigError("RerunLive needs at least one sink")
        for s in specs:
            if not isinstance(s, RrdDirectory | GrpcViewer | ServeWebViewer):
                raise ConfigError(
                    f"unknown Rerun sink {s!r}; use RrdDirectory, GrpcViewer or ServeWebViewer"
                )
        if sum(isinstance(s, ServeWebViewer) for s in specs) > 1:
            raise ConfigError("at most one ServeWebViewer per RerunLive")
        if not (isinstance(maxsize, int) and maxsize >= 1):
            raise ConfigError(f"maxsize must be an int >= 1, was {maxsize!r}")
        if not (math.isfinite(flush_timeout_s) and flush_timeout_s > 0):
            raise ConfigError(f"flush_timeout_s must be positive, was {flush_timeout_s!r}")
        for name, x in (("send_every_s", send_every_s), ("max_samples_per_s", max_samples_per_s)):
            if not (isinstance(x, int | float) and math.isfinite(x) and x > 0):
                raise ConfigError(f"{name} must be a positive number, was {x!r}")
        if not (isinstance(slow_every_s, int | float) and 0 <= slow_every_s < math.inf):
            raise ConfigError(f"slow_every_s must be >= 0, was {slow_every_s!r}")
        if not (isinstance(viewer_rate_hz, int | float) and viewer_rate_hz > 0):
            raise ConfigError(f"viewer_rate_hz must be > 0 (inf: no cap), was {viewer_rate_hz!r}")
        from articulation.dashboards.blueprints import live_blueprint

        live_blueprint("probe", window_s=window_s)  # validates window_s here, not in the worker
        self._specs = specs
        self._window_s = float(window_s)
        self._layout = layout or default_layout()
        self._geometry = geometry
        self._flush_timeout_s = float(flush_timeout_s)
        self._send_every_s = float(send_every_s)
        self._max_samples_per_s = float(max_samples_per_s)  # viewers only: files get all
        # per vehicle: the parts held, when the oldest of them was submitted, the last send
        self._held: dict[str, tuple[LiveParts, float]] = {}
        self._slow_every_s = float(slow_every_s)
        self._compact = bool(compact_on_close)
        self._slow: dict[str, LiveParts] = {}  # slow series held back, by vehicle
        # by vehicle: when each group of slow series (a member's, the state levels) is due
        self._slow_due: dict[str, dict[str, float]] = {}
        self._slow_order = ["", *tv.member_points_m(self._layout)[0]]  # the groups' turns
        self._viewer_rate_hz = float(viewer_rate_hz)
        # by vehicle and stream (0 files, 1 viewers): the top view's member rows last sent
        self._members_memo: dict[tuple[str, int], dict] = {}
        self._last_send: dict[str, float] = {}
        self._lag_s: dict[str, float] = {}
        for s in specs:
            if isinstance(s, RrdDirectory):
                Path(s.path).mkdir(parents=True, exist_ok=True)
        self._serve = next((s for s in specs if isinstance(s, ServeWebViewer)), None)
        self._server: subprocess.Popen | None = None
        if self._serve is not None:
            self._server = self._start_server(self._serve)
        self._recordings: dict[str, Any] = {}
        # the shared bounded-queue worker: submit never blocks, drops and errors are counted
        self._worker = QueueWorker(
            self._log,
            maxsize,
            name="rerun-live",
            on_stop=self._finish,
            counters=("samples", "decimated", "capped", "sends"),
            idle_s=min(0.1, self._send_every_s / 4),
            on_idle=self._send_due,
        )

    # -- server ------------------------------------------------------------------------------

    @staticmethod
    def _start_server(spec: ServeWebViewer) -> subprocess.Popen:
        env = dict(os.environ)
        env.setdefault("CI", "1")  # the viewer's analytics are off whenever CI is set
        env.setdefault("TELEMETRY_ENABLED", "false")
        cmd = [
            str(rerun_binary()),
            "--serve-web",
            "--bind",
            "127.0.0.1",
            "--port",
            str(spec.grpc_port),
            "--web-viewer-port",
            str(spec.web_port),
            "--server-memory-limit",
            spec.server_memory_limit,
            "--hide-welcome-screen",
        ]
        try:
            return subprocess.Popen(
                cmd,
                stdin=subprocess.DEVNULL,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
                env=env,
                start_new_session=True,
                preexec_fn=_die_with_parent,
            )
        except OSError as exc:
            raise ConfigError(f"cannot start the Rerun web viewer ({cmd[0]}): {exc}") from exc

    @property
    def viewer_url(self) -> str | None:
        """URL of the served web viewer, or None without a :class:`ServeWebViewer` sink."""
        return None if self._serve is None else self._serve.viewer_url

    def wait_ready(self, timeout_s: float = 10.0) -> bool:
        """Wait until the served web viewer and proxy accept connections on 127.0.0.1.

        Returns False on timeout, if the server exited, or when nothing is served.
        """
        if self._serve is None or self._server is None:
            return False
        deadline = time.monotonic() + timeout_s
        ports = [self._serve.grpc_port, self._serve.web_port]
        while time.monotonic() < deadline:
            if self._server.poll() is not None:
                return False
            try:
                for p in list(ports):
                    with socket.create_connection(("127.0.0.1", p), timeout=0.2):
                        ports.remove(p)
            except OSError:
                time.sleep(0.05)
                continue
            if not ports:
                return True
        return False

    # -- ingest side -------------------------------------------------------------------------

    @property
    def last_error(self) -> str | None:
        """``"Type: message"`` of the last error counted, or None."""
        return self._worker.last_error

    def submit(self, update: MonitorUpdate, health: HealthReport | None = None) -> bool:
        """Queue one update (and the vehicle's health after it) without blocking.

        Parameters
        ----------
        update : MonitorUpdate
        health : HealthReport, optional
            ``VehicleMonitor.health()`` taken right after the update (frozen: the worker reads
            it later as it was).

        Returns
        -------
        bool
            True if queued; False if dropped because the queue was full or the bridge closed.
        """
        return self._worker.submit((update, health, time.monotonic()))

    def counters(self) -> dict[str, int]:
        """``submitted``, ``logged`` (updates taken by the worker: sent or held to be sent
        with the next), ``dropped`` (updates, queue full or closed), ``errors``, ``samples``
        (scalar samples sent), ``decimated`` (samples thinned out under back-pressure),
        ``capped`` (samples left out of the viewers' stream by ``viewer_rate_hz``),
        ``sends`` (one ``send_columns`` per entity each), ``queued`` (waiting now) and
        ``lag_ms``: the longest a vehicle's update waited between :meth:`submit` and its send,
        in the latest send of each vehicle, ms."""
        c = self._worker.counters()
        return {
            "submitted": c["submitted"],
            "logged": c["delivered"],
            "dropped": c["dropped"],
            "errors": c["failed"],
            "samples": c["samples"],
            "decimated": c["decimated"],
            "capped": c["capped"],
            "sends": c["sends"],
            "queued": c["queued"],
            "lag_ms": round(1000.0 * max(self._lag_s.values(), default=0.0)),
        }

    def lag_s(self) -> dict[str, float]:
        """By vehicle: how long its oldest update in the latest send waited since
        :meth:`submit`, s (the live view's lag behind ingest, before the viewer's own)."""
        return dict(self._lag_s)

    def stats(self) -> dict[str, int]:
        """The counters under the names of ``articulation.service.bridge.bridge_stats``."""
        c = self._worker.counters()
        return {k: c[k] for k in ("submitted", "delivered", "dropped", "failed", "queued")}

    # -- worker ------------------------------------------------------------------------------

    def _recording(self, vehicle_id: str) -> tuple[Any, Any]:
        """The vehicle's two streams: (files, viewers), None where it has no such sink; the
        files get every sample, the viewers what the live budget allows."""
        recs = self._recordings.get(vehicle_id)
        if recs is not None:
            return recs
        rr = _rr()
        from articulation.dashboards.blueprints import live_blueprint

        bp = live_blueprint(vehicle_id, window_s=self._window_s, geometry=self._geometry)
        files, viewers = [], []
        for s in self._specs:
            if isinstance(s, RrdDirectory):
                files.append(rr.FileSink(str(Path(s.path) / f"{_safe_file_stem(vehicle_id)}.rrd")))
            elif isinstance(s, GrpcViewer):
                viewers.append(rr.GrpcSink(s.url))
            else:
                viewers.append(rr.GrpcSink(s.grpc_url))
        made: list[Any] = []
        try:
            for sinks in (files, viewers):
                if not sinks:
                    made.append(None)
                    continue
                rec = rr.RecordingStream(
                    ent.application_id(vehicle_id), recording_id=ent.recording_id(vehicle_id)
                )
                made.append(rec)
                # send_blueprint makes it the active and the default blueprint; passing it to
                # set_sinks as well sent all its 68 chunks twice, which a viewer ingests
                # before the first data (issue 14, item 5: 20-odd chunks a frame)
                rec.set_sinks(*sinks)
                rec.send_blueprint(bp)
                log_static(rec, vehicle_id, self._layout, self._geometry)
        except Exception:
            # never keep a stream without working sinks: it would buffer in memory for good;
            # the vehicle's next update tries again
            for rec in made:
                if rec is not None:
                    with contextlib.suppress(Exception):
                        rec.disconnect()
            raise
        recs = (made[0], made[1])
        self._recordings[vehicle_id] = recs
        return recs

    def _log(self, item: tuple[MonitorUpdate, HealthReport | None, float]) -> None:
        update, health, t_submit = item
        parts = LiveParts.of_update(update, health, self._layout)
        held = self._held.get(update.vehicle_id)
        if held is None:
            self._held[update.vehicle_id] = (parts, t_submit)
        else:
            held[0].merge(parts)
        self._send_due()

    def _send_due(self, everything: bool = False) -> None:
        """Send the held parts of every vehicle whose oldest held update has waited
        ``send_every_s`` (all of them with ``everything``), and the held slow series whose
        group's turn has come of a vehicle that sends nothing else now (its stream paused or
        ended: they would otherwise wait for its next update)."""
        now = time.monotonic()
        for vid, (parts, t_first) in list(self._held.items()):
            if not everything and now - t_first < self._send_every_s:
                continue
            del self._held[vid]
            self._send(vid, parts, t_first, now, everything)
        if everything:
            return
        for vid, slow in list(self._slow.items()):
            if vid in self._held:
                continue
            due = self._slow_due.get(vid, {})
            groups = {self._slow_group(vid, p) for p in slow.scalars}
            if any(now >= due.get(g, math.inf) for g in groups if g is not None):
                self._send(vid, LiveParts(vid), now, now, slow_only=True)

    def _slow_group(self, vid: str, path: str) -> str | None:
        """The group of a slow series (``path`` under a member's displacement subtree: that
        member; the state levels: their own), or None for a series sent at once."""
        root = ent.displacement_root(vid) + "/"
        if path.startswith(root):
            return path[len(root) :].partition("/")[0]
        return "" if path == ent.health_states_path(vid) else None

    def _due_slow_groups(self, vid: str, groups: set[str], now: float) -> set[str]:
        """The slow groups of ``groups`` whose turn has come (their due time is then moved
        on by ``slow_every_s``). A group seen for the first time gets a turn in the next
        ``slow_every_s`` at an even offset, in the order the layout's members come, so that
        the groups' turns are spread over the interval instead of all falling together."""
        due = self._slow_due.setdefault(vid, {})
        order = self._slow_order
        k = len(order)
        out = set()
        for g in sorted(groups):
            if g not in due:
                i = order.index(g) if g in order else len(due)
                due[g] = now + self._slow_every_s * (i % k) / k
            if now >= due[g]:
                out.add(g)
                due[g] = max(due[g] + self._slow_every_s, now)
        return out

    def _send(
        self,
        vid: str,
        parts: LiveParts,
        t_first: float,
        now: float,
        everything: bool = False,
        slow_only: bool = False,
    ) -> None:
        """Send ``parts`` (and the held slow series whose turn has come) to the vehicle's
        streams; ``slow_only``: nothing but held slow series, which leaves the lag and the
        sample budget's clock as they were."""
        file_rec, view_rec = self._recording(vid)
        slow = self._slow.pop(vid, None)
        if slow is not None:  # earlier slow series first, in time order
            slow.merge(parts)
            parts = slow
        if not everything and self._slow_every_s > 0:
            groups = {self._slow_group(vid, p) for p in parts.scalars} - {None}
            due = self._due_slow_groups(vid, cast(set[str], groups), now)
            back = parts.split(lambda path: self._slow_group(vid, path) not in (None, *due))
            if back:
                self._slow[vid] = back
        span = max(self._send_every_s, now - self._last_send.get(vid, now - self._send_every_s))
        allowed = self._max_samples_per_s * span
        c = self._worker.counters()
        note = (
            f"live view: sent {now - t_first:.1f} s after ingest; {c['decimated']} samples "
            f"thinned and {c['dropped']} updates dropped under back-pressure so far"
        )
        if not slow_only:
            self._lag_s[vid] = now - t_first
            self._last_send[vid] = now
        sent = 0
        refresh = self._slow_every_s if self._slow_every_s > 0 else math.inf
        if file_rec is not None:  # files first: every sample
            memo = self._members_memo.setdefault((vid, 0), {})
            sent = parts.send(file_rec, self._layout, self._geometry, note, memo, refresh)
        if view_rec is not None:
            if math.isfinite(self._viewer_rate_hz):  # then the viewers: fast series capped
                self._worker.count("capped", parts.cap_rate(self._viewer_rate_hz))
            n = parts.n_samples()
            if n > allowed:  # and thinned to the budget
                self._worker.count("decimated", parts.decimate(math.ceil(2.0 * n / allowed)))
            memo = self._members_memo.setdefault((vid, 1), {})
            sent_view = parts.send(view_rec, self._layout, self._geometry, note, memo, refresh)
            sent = sent if file_rec is not None else sent_view
        self._worker.count("samples", sent)
        self._worker.count("sends")

    def _finish(self) -> None:
        """On the worker, once the queue is drained: send what is held, flush and disconnect
        every recording."""
        try:
            self._send_due(everything=True)
            for vid in list(self._slow):  # slow series held back, nothing else held
                self._send(vid, LiveParts(vid), time.monotonic(), time.monotonic(), True)
        except Exception as exc:  # noqa: BLE001 - counted; the recordings still get flushed
            self._worker.fail(exc)
        for rec in [r for recs in self._recordings.values() for r in recs if r is not None]:
            try:
                rec.flush(timeout_sec=self._flush_timeout_s)
            except Exception as exc:  # noqa: BLE001 - e.g. a viewer that never answered
                self._worker.fail(exc)
            with contextlib.suppress(Exception):
                rec.disconnect()

    def close(self, timeout_s: float = 15.0) -> None:
        """Stop accepting, log what is queued, flush every recording, stop the worker and the
        served viewer. Waits at most about ``timeout_s`` s; never raises."""
        self._worker.close(timeout_s)
        if self._server is not None:
            self._stop_server(self._server)
            self._server = None
        if self._compact:
            for path in self.saved_paths():
                self._compact_file(path, timeout_s)

    def saved_paths(self) -> list[Path]:
        """The ``.rrd`` files of the :class:`RrdDirectory` sinks, one per vehicle seen."""
        return [
            Path(s.path) / f"{_safe_file_stem(vid)}.rrd"
            for s in self._specs
            if isinstance(s, RrdDirectory)
            for vid in self._recordings
        ]

    def _compact_file(self, path: Path, timeout_s: float) -> None:
        """``rerun rrd optimize`` ``path`` in place; never raises (a failure is counted)."""
        tmp = path.with_name(path.name + ".optimizing")
        try:
            subprocess.run(
                [str(rerun_binary()), "rrd", "optimize", str(path), "-o", str(tmp)],
                stdin=subprocess.DEVNULL,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.PIPE,
                env={**os.environ, "CI": "1"},
                timeout=max(30.0, timeout_s),
                check=True,
            )
            os.replace(tmp, path)
        except (OSError, subprocess.SubprocessError) as exc:
            self._worker.fail(exc)
            with contextlib.suppress(OSError):
                tmp.unlink()

    @staticmethod
    def _stop_server(proc: subprocess.Popen) -> None:
        with contextlib.suppress(OSError):
            proc.terminate()
        try:
            proc.wait(5.0)
        except subprocess.TimeoutExpired:
            with contextlib.suppress(OSError):
                proc.kill()
            with contextlib.suppress(subprocess.TimeoutExpired):
                proc.wait(5.0)

    def __enter__(self) -> RerunLive:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
