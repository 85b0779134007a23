"""Tokens: stored hashed only, verified by hash, roles and vehicle lists, the admin CLI."""

from __future__ import annotations

import hashlib
import subprocess
import sys

import pytest

from articulation.errors import DataError, ParameterError
from articulation.service.auth import (
    Principal,
    authenticate,
    create_token,
    require_ingest,
    require_role,
)
from articulation.service.problems import AuthenticationError, PermissionDeniedError
from articulation.service.store import Store
from tests.service.conftest import REPO


@pytest.fixture
def store(store_target):
    s = Store(store_target)
    yield s
    s.close()


def test_only_the_hash_is_stored(store_target, store):
    token = create_token(store, "ingest", "gw", ["bus-1", "bus-2"])
    assert token.startswith("art_") and len(token) >= 40
    (rec,) = store.tokens()
    assert rec.token_sha256 == hashlib.sha256(token.encode()).hexdigest()
    store.close()
    if isinstance(store_target, str):  # PostgreSQL: what its tokens table holds
        import psycopg

        with psycopg.connect(store_target) as con:
            raw = repr(con.execute("SELECT * FROM tokens").fetchall()).encode()
    else:  # SQLite: every byte of the store's files
        raw = b"".join(p.read_bytes() for p in store.path.parent.iterdir() if p.is_file())
    assert token.encode() not in raw
    assert token.split("_", 1)[1].encode() not in raw


def test_a_token_authenticates_as_its_principal_until_revoked_and_its_role_limits_it(store):
    t_in = create_token(store, "ingest", "gw", ["bus-1"])
    t_rd = create_token(store, "read", "depot")
    assert authenticate(store, t_in) == Principal("gw", "ingest", ("bus-1",))
    assert authenticate(store, t_rd) == Principal("depot", "read", ())
    for bad in (
        None,
        "",
        "short",
        t_rd + "x",
        t_rd[:-1] + ("A" if t_rd[-1] != "A" else "B"),
        "has spaces in it, a lot of them",
    ):
        with pytest.raises(AuthenticationError, match="missing or invalid bearer token"):
            authenticate(store, bad)
    assert store.revoke_token("depot") and not store.revoke_token("nobody")
    with pytest.raises(AuthenticationError):
        authenticate(store, t_rd)
    gw = authenticate(store, t_in)
    assert require_ingest(gw, "bus-1") is gw
    with pytest.raises(PermissionDeniedError, match="may not send for vehicle 'bus-2'"):
        require_ingest(gw, "bus-2")
    with pytest.raises(PermissionDeniedError, match="needs one of \\['read', 'maintain'\\]"):
        require_role(gw, "read", "maintain")


@pytest.mark.parametrize(
    "role,name,vehicles,fragment",
    [
        ("admin", "x", (), "role must be one of"),
        ("read", "has space", (), "token name must match"),
        ("ingest", "gw", (), "must list the vehicles"),
        ("read", "r", ("bus-1",), "only ingest tokens carry a vehicle list"),
        ("ingest", "gw", ("bad id!",), "does not match"),
    ],
)
def test_create_token_refuses_bad_requests(store, role, name, vehicles, fragment):
    with pytest.raises(ParameterError, match=fragment):
        create_token(store, role, name, vehicles)


def test_token_names_are_unique(store):
    create_token(store, "read", "depot")
    with pytest.raises(DataError, match="already exists"):
        create_token(store, "maintain", "depot")


def test_admin_cli_creates_lists_and_revokes(tmp_path, capsys, store_setting):
    from articulation.service.__main__ import main

    d = ["--data-dir", str(tmp_path / "d")] + (["--store", store_setting] if store_setting else [])
    # Once as a real command line (the module entry point), then in-process.
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "articulation.service",
            "token",
            "create",
            "--role",
            "ingest",
            "--name",
            "bus-1-gw",
            "--vehicle",
            "bus-1",
            "--vehicle",
            "bus-2",
            *d,
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    token = out.stdout.strip()
    assert main(["token", "list", *d]) == 0
    listing = capsys.readouterr().out
    assert '"name": "bus-1-gw"' in listing and token not in listing
    assert '"vehicles": ["bus-1", "bus-2"]' in listing
    s = Store(store_setting or tmp_path / "d" / "articulation.sqlite3")
    try:
        assert authenticate(s, token).vehicles == ("bus-1", "bus-2")
    finally:
        s.close()
    assert main(["token", "revoke", "--name", "bus-1-gw", *d]) == 0
    main(["token", "list", *d])
    assert '"revoked": true' in capsys.readouterr().out
    assert main(["token", "revoke", "--name", "nobody", *d]) == 1
    assert main(["token", "create", "--role", "read", "--name", "x", "--vehicle", "b", *d]) == 2
    assert "only ingest tokens" in capsys.readouterr().err
    assert main(["vehicle", "add", "bus-9", *d]) == 0
    assert "bus-9: registered" in capsys.readouterr().out
