"""Administration from the command line: tokens and vehicle registration in a service store.

Usage (the store is the one ``articulation serve --data-dir DIR`` uses)::

    python -m articulation.service token create --data-dir DIR --role ingest --name bus-1 \
        --vehicle bus-1
    python -m articulation.service token create --data-dir DIR --role maintain --name alice
    python -m articulation.service token list --data-dir DIR
    python -m articulation.service token revoke --data-dir DIR --name alice
    python -m articulation.service vehicle add --data-dir DIR bus-1 bus-2

``token create`` prints the plain token once on stdout; only its hash is stored. ``vehicle add``
needs the monitor (it stores the vehicle's initial checkpoint).
"""

from __future__ import annotations

import argparse
import json
import sys

from articulation.errors import ArticulationError
from articulation.service.auth import ROLES, create_token
from articulation.service.config import load_settings
from articulation.service.store import Store


def _store(args) -> Store:
    s = load_settings(config_file=args.config, data_dir=args.data_dir)
    return Store(s.db_path, synchronous=s.sqlite_synchronous)


def _token_create(args) -> int:
    store = _store(args)
    try:
        print(create_token(store, args.role, args.name, args.vehicle or ()))
    finally:
        store.close()
    return 0


def _token_list(args) -> int:
    store = _store(args)
    try:
        for t in store.tokens():
            print(json.dumps({"name": t.name, "role": t.role, "vehicles": list(t.vehicles),
                              "created_unix_s": t.created_unix_s, "revoked": t.revoked}))
    finally:
        store.close()
    return 0


def _token_revoke(args) -> int:
    store = _store(args)
    try:
        if not store.revoke_token(args.name):
            print(f"no token named {args.name!r}", file=sys.stderr)
            return 1
    finally:
        store.close()
    return 0


def _vehicle_add(args) -> int:
    from articulation.layout import default_layout
    from articulation.service.fleet import Fleet

    store = _store(args)
    try:
        fleet = Fleet(store, default_layout())
        for vid in args.vehicle_ids:
            print(f"{vid}: {'registered' if fleet.register(vid) else 'already registered'}")
    finally:
        store.close()
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m articulation.service",
                                description="Administer a service store: tokens and vehicles.")
    sub = p.add_subparsers(dest="what", required=True)

    def common(q):
        q.add_argument("--data-dir", help="service data directory (default from settings)")
        q.add_argument("--config", help="TOML config file with a [service] table")

    tok = sub.add_parser("token", help="create, list or revoke API tokens")
    tsub = tok.add_subparsers(dest="action", required=True)
    c = tsub.add_parser("create", help="create a token and print it once")
    common(c)
    c.add_argument("--role", required=True, choices=ROLES)
    c.add_argument("--name", required=True, help="unique name (journaled as who)")
    c.add_argument("--vehicle", action="append", help="vehicle an ingest token may send for "
                                                      "(repeat for several)")
    c.set_defaults(func=_token_create)
    ls = tsub.add_parser("list", help="list tokens (never the tokens themselves)")
    common(ls)
    ls.set_defaults(func=_token_list)
    rv = tsub.add_parser("revoke", help="revoke a token by name")
    common(rv)
    rv.add_argument("--name", required=True)
    rv.set_defaults(func=_token_revoke)

    veh = sub.add_parser("vehicle", help="register vehicles")
    vsub = veh.add_subparsers(dest="action", required=True)
    a = vsub.add_parser("add", help="register one or more vehicles")
    common(a)
    a.add_argument("vehicle_ids", nargs="+")
    a.set_defaults(func=_vehicle_add)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except ArticulationError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
