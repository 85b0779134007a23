"""The FastAPI application: :func:`create_app` (factory) and its lifespan.

The app is thin (architecture sketch): routes authenticate, decode, call
:class:`~articulation.service.fleet.Fleet` in the thread pool (processing is CPU work and must
not block the event loop) and shape the response. The lifespan opens the SQLite store, builds
the fleet, registers the vehicles named in the settings and closes everything on shutdown.

Every error is an :class:`~articulation.service.schemas.ErrorBody` JSON document with a
stable ``error`` code, including the 413 for oversized bodies (a small ASGI middleware, notes
2.3, because the framework's own limit answers in plain text) and the 422 of request
validation (without echoing the input, which could be megabytes of samples).
"""

from __future__ import annotations

import logging
from contextlib import asynccontextmanager

import pydantic
from fastapi import FastAPI
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.routing import Match

from articulation.errors import ArticulationError
from articulation.layout import Layout, default_layout
from articulation.service.bridge import NullBridge, RerunBridge
from articulation.service.config import Settings, load_settings
from articulation.service.deps import ServiceCounters
from articulation.service.fleet import Fleet
from articulation.service.problems import PayloadTooLargeError, http_status_of
from articulation.service.schemas import BatchIn
from articulation.service.store import DataDirLock, Store

__all__ = ["create_app", "error_response"]

log = logging.getLogger("articulation.service")


def error_response(status: int, code: str, detail: str, errors=None,
                   headers=None) -> JSONResponse:
    """The JSON error body every route uses."""
    body = {"error": code, "detail": detail}
    if errors is not None:
        body["errors"] = errors
    return JSONResponse(body, status_code=status, headers=headers)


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
            resp = error_response(413, "too_large", f"request body of {int(declared)} bytes "
                                  f"exceeds the limit of {self.max_bytes} bytes")
            return await resp(scope, receive, send)
        seen = 0
        limit = self.max_bytes

        async def limited():
            nonlocal seen
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > limit:
                    raise PayloadTooLargeError(f"request body exceeds the limit of {limit} bytes")
            return message

        await self.app(scope, limited, send)


def _allowed_methods(request) -> list[str]:
    """Every method some route of the app serves on the request's path."""
    methods: set[str] = set()
    for route in request.app.routes:
        match, _ = route.matches({**request.scope, "method": "GET", "type": "http"})
        if match != Match.NONE:
            methods |= set(getattr(route, "methods", None) or ())
    return sorted(methods)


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

    @app.exception_handler(Exception)
    async def _unexpected(request, exc: Exception):
        # Still JSON, still the one error body; the traceback goes to the log, not the client.
        if c := counters(request):
            c.reject("internal_error")
        log.error("unhandled error on %s", request.url.path, exc_info=exc)
        return error_response(500, "internal_error", f"internal error ({type(exc).__name__})")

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
        codes = {400: "bad_request", 401: "unauthorized", 403: "forbidden", 404: "not_found",
                 405: "method_not_allowed", 413: "too_large", 415: "unsupported_media_type"}
        code = codes.get(exc.status_code, "http_error")
        if c := counters(request):
            c.reject(code)
        headers = dict(getattr(exc, "headers", None) or {})
        if exc.status_code == 405:
            # Starlette names only the first route matching the path; a path served by several
            # routes (GET and PUT on a vehicle) must list them all (RFC 9110, Allow).
            headers["Allow"] = ", ".join(_allowed_methods(request))
        return error_response(exc.status_code, code, str(exc.detail), headers=headers or None)


def _openapi_with_batch_schema(app: FastAPI):
    """OpenAPI generator that also publishes the JSON batch schema the ingest route reads."""
    base = app.openapi

    def openapi():
        if app.openapi_schema:
            return app.openapi_schema
        schema = base()
        batch = BatchIn.model_json_schema(ref_template="#/components/schemas/{model}")
        comps = schema.setdefault("components", {}).setdefault("schemas", {})
        comps.update(batch.pop("$defs", {}))
        comps["BatchIn"] = batch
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
    from articulation.service.routes import alarms, health, ingest, system, vehicles

    settings = settings or load_settings()
    layout = layout or default_layout()
    bridge = bridge or NullBridge()

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        dir_lock = DataDirLock(settings.data_dir)
        try:
            store = Store(settings.db_path, synchronous=settings.sqlite_synchronous)
        except BaseException:
            dir_lock.release()
            raise
        try:
            fleet = Fleet(store, layout, monitor_class, bridge,
                          settings.health_snapshot_interval_s)
            for vid in settings.vehicles:
                fleet.register(vid)
            fleet.warm_up()
            app.state.settings = settings
            app.state.store = store
            app.state.fleet = fleet
            app.state.layout = layout
            app.state.counters = ServiceCounters()
            yield
        finally:
            bridge.close()
            store.close()
            dir_lock.release()

    app = FastAPI(
        title="articulation service",
        version="0.1.0",
        summary="Ingest, health queries and alarms for the articulation of articulated buses",
        lifespan=lifespan,
    )
    app.add_middleware(BodyLimit, max_bytes=settings.max_body_bytes)
    _install_error_handlers(app)
    for module in (system, vehicles, ingest, health, alarms):
        app.include_router(module.router)
    app.openapi = _openapi_with_batch_schema(app)
    return app
