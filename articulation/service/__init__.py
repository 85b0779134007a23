"""The service: FastAPI ingest, health queries, alarms and persistence over the library.

Layout (style anchors, section (b)): :mod:`.app` (factory and lifespan), :mod:`.config`
(settings), :mod:`.deps` (dependencies), :mod:`.schemas` (API models), :mod:`.store` (SQLite),
:mod:`.auth` (tokens and roles), :mod:`.fleet` (monitors per vehicle, ingest, commands),
:mod:`.codec` (request bodies to batches), :mod:`.bridge` (hand-off to the Rerun live view),
:mod:`.problems` (error classes), :mod:`.admin` (tokens and vehicles from the command line),
``routes/`` (one module per resource). Only :mod:`.app`, :mod:`.deps`, :mod:`.schemas` and
``routes/`` import FastAPI or pydantic, and :mod:`.config` pydantic-settings. See
``docs/service.md``.
"""

__all__ = ["Settings", "create_app", "load_settings"]


def __getattr__(name: str):
    # Imported on first use: the `articulation` command imports this package to build its
    # parser, and the settings pull in numpy and pydantic-settings (--help must stay fast).
    if name in ("Settings", "load_settings"):
        from articulation.service import config

        return getattr(config, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def create_app(*args, **kwargs):
    """:func:`articulation.service.app.create_app` (imported on first use: FastAPI is heavy)."""
    from articulation.service.app import create_app as _create_app

    return _create_app(*args, **kwargs)
