"""Administration of a service store: tokens and vehicle registration, and the data-directory
checks ``articulation serve`` runs before it starts.

Commands (the store is the one ``articulation serve --data-dir DIR`` uses, or with
``--store postgresql://...`` the PostgreSQL store ``serve --store`` uses)::

    articulation token create --data-dir DIR --role ingest --name bus-1-gw --vehicle bus-1
    articulation token create --data-dir DIR --role maintain --name alice
    articulation token list --data-dir DIR
    articulation token revoke --data-dir DIR --name alice
    articulation vehicle add --data-dir DIR bus-1 bus-2
    articulation vehicle list --data-dir DIR
    articulation vehicle resync --data-dir DIR bus-1 42 --reason "gateway restarted its numbering"

``python -m articulation.service token ...`` is an alias running the same code. ``token
create`` prints the plain token once on stdout; only its hash is stored. The commands that
change the store create it if it is missing; ``list`` and ``revoke`` refuse a missing one (a
mistyped ``--data-dir`` would otherwise show an empty store). Everything heavy is imported
inside the commands: building the parser must stay cheap (``articulation --help``).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # the parser is built without importing these (numpy)
    from articulation.service.config import Settings
    from articulation.service.store import Store

__all__ = ["ROLE_CHOICES", "add_commands", "loose_permissions", "open_store", "preflight"]

#: The roles of :data:`articulation.service.auth.ROLES`, repeated here so that building the
#: parser does not import the store (numpy); a test keeps the two equal.
ROLE_CHOICES = ("ingest", "read", "maintain")

_STORE_FILES = ("", "-wal", "-shm")


def loose_permissions(settings: Settings) -> list[str]:
    """Warnings for the data directory and store files that others may read or enter.

    New directories and files are created 0700 / 0600; existing ones keep the mode the
    operator gave them (a backup group, say), so they are reported, never changed.
    """
    found = []
    paths = (
        [settings.data_dir]
        + [Path(f"{settings.db_path}{s}") for s in _STORE_FILES]
        + [settings.data_dir / "service.lock"]
    )
    for p in paths:
        try:
            mode = p.stat().st_mode & 0o777
        except OSError:
            continue
        if mode & 0o077:
            what = "data directory" if p == settings.data_dir else "store file"
            found.append(
                f"{what} {str(p)!r} is open to other users (mode {mode:04o}); "
                f"chmod {'700' if p.is_dir() else '600'} it to close it"
            )
    return found


def _warn(settings) -> None:
    for text in loose_permissions(settings):
        print(f"articulation: warning: {text}", file=sys.stderr)


def open_store(settings: Settings, *, create: bool = True) -> Store:
    """The :class:`~articulation.service.store.Store` of ``settings``, after the permission
    warnings; with ``create=False`` a missing SQLite store is an error naming the path (a
    PostgreSQL store's database must exist: a mistyped one is a connection error)."""
    from articulation.errors import ConfigError
    from articulation.service.store import Store

    if settings.store:
        return Store(settings.store)
    d = settings.data_dir
    if d.exists() and not d.is_dir():
        raise ConfigError(f"data directory {str(d)!r} is a file, not a directory")
    if not create and not settings.db_path.is_file():
        raise ConfigError(
            f"no store at {str(settings.db_path)!r} (check --data-dir; the "
            f"store is created by 'articulation serve', 'token create' or "
            f"'vehicle add')"
        )
    store = Store(settings.db_path, synchronous=settings.sqlite_synchronous)
    _warn(settings)
    return store


def preflight(settings: Settings) -> None:
    """Open and close what the service's start-up opens (the store's one-process lock, the
    store), so that an unusable data directory or an unreachable PostgreSQL server is reported
    in one line before anything starts."""
    from articulation.service.store import lock_store

    lock = lock_store(settings.store_target, settings.data_dir)
    try:
        open_store(settings).close()
    finally:
        lock.release()


def _settings(args):
    from articulation.service.config import load_settings

    return load_settings(config_file=args.config, data_dir=args.data_dir, store=args.store)


def _token_create(args) -> int:
    from articulation.service.auth import create_token

    store = open_store(_settings(args))
    try:
        print(create_token(store, args.role, args.name, args.vehicle or ()))
    finally:
        store.close()
    return 0


def _token_list(args) -> int:
    store = open_store(_settings(args), create=False)
    try:
        for t in store.tokens():
            print(
                json.dumps(
                    {
                        "name": t.name,
                        "role": t.role,
                        "vehicles": list(t.vehicles),
                        "created_unix_s": t.created_unix_s,
                        "revoked": t.revoked,
                    }
                )
            )
    finally:
        store.close()
    return 0


def _token_revoke(args) -> int:
    store = open_store(_settings(args), create=False)
    try:
        if not store.revoke_token(args.name):
            print(f"articulation: no token named {args.name!r}", file=sys.stderr)
            return 1
    finally:
        store.close()
    return 0


def _vehicle_add(args) -> int:
    from articulation.layout import default_layout
    from articulation.service.fleet import Fleet

    store = open_store(_settings(args))
    try:
        fleet = Fleet(store, default_layout())
        for vid in args.vehicle_ids:
            print(f"{vid}: {'registered' if fleet.register(vid) else 'already registered'}")
    finally:
        store.close()
    return 0


def _vehicle_list(args) -> int:
    store = open_store(_settings(args), create=False)
    try:
        for v in store.vehicles():
            print(
                json.dumps(
                    {
                        "vehicle_id": v.vehicle_id,
                        "n_batches": v.n_batches,
                        "last_seq": v.last_seq,
                        "last_t_end_s": v.last_t_end_s,
                        "n_gaps": v.n_gaps,
                        "created_unix_s": v.created_unix_s,
                    }
                )
            )
    finally:
        store.close()
    return 0


def _vehicle_resync(args) -> int:
    import getpass

    from articulation.service.fleet import resync_offline

    settings = _settings(args)
    rec = resync_offline(
        settings.data_dir,
        args.vehicle_id,
        args.next_seq,
        who=f"cli:{getpass.getuser()}",
        reason=args.reason,
        db_filename=settings.db_filename,
        max_seq_jump=settings.max_seq_jump,
        store=settings.store,
    )
    print(
        json.dumps(
            {
                "vehicle_id": rec.vehicle_id,
                "resync_id": rec.resync_id,
                "previous_last_seq": rec.previous_last_seq,
                "last_seq": rec.last_seq,
                "next_seq": rec.next_seq,
                "moved_batches": len(rec.moved_batches),
                "closed_gaps": len(rec.closed_gaps),
            }
        )
    )
    return 0


def _seq(text: str) -> int:
    from articulation.batches import MAX_SEQ, is_seq

    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number, was {text!r}") from None
    if not is_seq(value):
        raise argparse.ArgumentTypeError(f"must be in [0, {MAX_SEQ}], was {value}")
    return value


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Add ``token`` and ``vehicle`` to the sub-command action ``sub`` of a parser."""
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument(
        "--data-dir",
        help="the service's data directory (default: the settings' data_dir, ./articulation-data)",
    )
    common.add_argument(
        "--store",
        metavar="URL",
        help="the service's PostgreSQL store, postgresql://user@host:port/database (default: "
        "the settings' store, else the SQLite file in the data directory)",
    )
    common.add_argument("--config", help="TOML config file with a [service] table")

    tok = sub.add_parser(
        "token",
        help="create, list or revoke the service's API tokens",
        description="API tokens of a service store. Roles: ingest (sends "
        "batches for the vehicles it lists), read (queries), "
        "maintain (queries, registers vehicles, alarm commands).",
    )
    tsub = tok.add_subparsers(dest="action", required=True, metavar="ACTION")
    c = tsub.add_parser(
        "create",
        parents=[common],
        help="create a token and print it once",
        description="Create a token and print it once on stdout (only its hash is stored).",
    )
    c.add_argument("--role", required=True, choices=ROLE_CHOICES)
    c.add_argument("--name", required=True, help="unique name (journaled as who)")
    c.add_argument(
        "--vehicle",
        action="append",
        help="vehicle an ingest token may send for (repeat for several)",
    )
    c.set_defaults(func=_token_create)
    ls = tsub.add_parser("list", parents=[common], help="list tokens (never the tokens themselves)")
    ls.set_defaults(func=_token_list)
    rv = tsub.add_parser("revoke", parents=[common], help="revoke a token by name")
    rv.add_argument("--name", required=True)
    rv.set_defaults(func=_token_revoke)

    veh = sub.add_parser(
        "vehicle",
        help="register, list or resync the service's vehicles",
        description="Vehicles of a service store.",
    )
    vsub = veh.add_subparsers(dest="action", required=True, metavar="ACTION")
    a = vsub.add_parser("add", parents=[common], help="register one or more vehicles")
    a.add_argument("vehicle_ids", nargs="+", metavar="VEHICLE_ID")
    a.set_defaults(func=_vehicle_add)
    vl = vsub.add_parser("list", parents=[common], help="list the registered vehicles")
    vl.set_defaults(func=_vehicle_list)
    rs = vsub.add_parser(
        "resync",
        parents=[common],
        help="let a vehicle's batch numbering continue at NEXT_SEQ",
        description="Repair a vehicle's sequence numbering while the service is stopped (while "
        "it runs: POST /v1/vehicles/{id}/resync). For a sender that restarted its "
        "numbering, or a far-future seq that was accepted and now refuses every "
        "normal batch: accepted batches numbered NEXT_SEQ or above leave the "
        "numbering (their data stays processed), and the next batch may carry "
        "NEXT_SEQ. Recorded with your user name and the reason.",
    )
    rs.add_argument("vehicle_id", metavar="VEHICLE_ID")
    rs.add_argument(
        "next_seq", metavar="NEXT_SEQ", type=_seq, help="the seq the sender's next batch carries"
    )
    rs.add_argument("--reason", required=True, help="why (recorded)")
    rs.set_defaults(func=_vehicle_resync)
