"""A throwaway PostgreSQL cluster for the tests: ``initdb`` in a temporary directory, the
server on a free loopback port, stopped (``-m immediate``) and removed at the end.

The binaries are found on ``PATH`` or under ``/usr/lib/postgresql/*/bin`` (Debian's
``postgresql`` package, which ``.ci/run`` installs, does not put them on ``PATH``). initdb and
postgres refuse to run as root, and CI runs as root: then both run as the ``postgres`` user
(which Debian's package creates) or, failing that, ``nobody``, owning the temporary directory.

Each store a test opens is a fresh schema of one database (:meth:`Cluster.new_store_url`):
creating a schema costs about a millisecond where a database costs a copy of its template.
The settings trade durability for speed (``fsync=off``): the tests kill clients, never the
server, so atomicity is what they exercise.
"""

from __future__ import annotations

import contextlib
import glob
import itertools
import os
import shutil
import socket
import subprocess
import tempfile
import time
from pathlib import Path

__all__ = ["Cluster", "find_binaries"]

USER = "articulation"
DATABASE = "articulation_test"
#: Set to 1 to skip the PostgreSQL tests on a machine without PostgreSQL (CI never sets it:
#: there a missing PostgreSQL fails those tests, rather than letting them pass unseen).
NO_POSTGRES_ENV = "ARTICULATION_TEST_NO_POSTGRES"


def find_binaries() -> Path | None:
    """The directory holding ``initdb``, ``pg_ctl`` and ``postgres``, or None."""
    on_path = shutil.which("initdb")
    candidates = [Path(on_path).resolve().parent] if on_path else []
    versions = sorted(
        glob.glob("/usr/lib/postgresql/*/bin"), key=lambda p: int(Path(p).parent.name), reverse=True
    )
    candidates += [Path(p) for p in versions]
    for d in candidates:
        if all((d / name).is_file() for name in ("initdb", "pg_ctl", "postgres")):
            return d
    return None


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _unprivileged_user() -> str:
    import pwd

    for name in ("postgres", "nobody"):
        with contextlib.suppress(KeyError):
            pwd.getpwnam(name)
            return name
    raise RuntimeError("running as root and neither user 'postgres' nor 'nobody' exists")


class Cluster:
    """A PostgreSQL server of its own (:meth:`start`, :meth:`stop`), trust authentication on
    127.0.0.1 only, superuser :data:`USER`, database :data:`DATABASE`."""

    def __init__(self, bin_dir: Path) -> None:
        self.bin_dir = bin_dir
        self.port = _free_port()
        root = os.geteuid() == 0
        # as root, in /tmp: the unprivileged user must reach it (TMPDIR may be root's own)
        self.root = Path(tempfile.mkdtemp(prefix="articulation-pg-", dir="/tmp" if root else None))
        self.data = self.root / "data"
        self.log = self.root / "server.log"
        self._as: list[str] = []
        self._schemas = itertools.count(1)
        if root:
            user = _unprivileged_user()
            self._as = ["runuser", "-u", user, "--"]
            shutil.chown(self.root, user)
        self.started = False

    def _run(self, *args: str, timeout_s: float = 120.0) -> None:
        done = subprocess.run(
            [*self._as, *args], capture_output=True, text=True, timeout=timeout_s, cwd=self.root
        )
        if done.returncode != 0:
            log = self.log.read_text()[-2000:] if self.log.exists() else ""
            raise RuntimeError(
                f"{' '.join(args[:1])} failed ({done.returncode}): {done.stderr[-2000:]}\n{log}"
            )

    def start(self) -> Cluster:
        b = self.bin_dir
        self._run(
            str(b / "initdb"),
            "-D",
            str(self.data),
            "-A",
            "trust",
            "-U",
            USER,
            "-E",
            "UTF8",
            "--locale=C",
            "--no-sync",
        )
        options = " ".join(
            (
                f"-p {self.port}",
                "-h 127.0.0.1",
                f"-k {self.root}",  # the Unix socket beside the data, not /run/postgresql
                "-c fsync=off",
                "-c synchronous_commit=off",
                "-c full_page_writes=off",
                "-c max_connections=300",
                "-c shared_buffers=32MB",
            )
        )
        self._run(
            str(b / "pg_ctl"), "-D", str(self.data), "-l", str(self.log), "-o", options, "-w",
            "start",
        )  # fmt: skip
        self.started = True
        import psycopg

        with psycopg.connect(self.url("postgres"), autocommit=True) as con:
            con.execute(f"CREATE DATABASE {DATABASE}")
        return self

    def url(self, database: str = DATABASE) -> str:
        """The URL of a database of this cluster."""
        return f"postgresql://{USER}@127.0.0.1:{self.port}/{database}"

    def new_store_url(self) -> str:
        """The URL of a fresh, empty schema: a store of its own."""
        import psycopg

        name = f"store_{next(self._schemas)}"
        with psycopg.connect(self.url(), autocommit=True) as con:
            con.execute(f"CREATE SCHEMA {name}")
        return f"{self.url()}?options=-csearch_path%3D{name}"

    def stop(self) -> None:
        """Stop the server at once (nothing to keep) and remove its directory."""
        try:
            if self.started:
                deadline = time.monotonic() + 30
                with contextlib.suppress(RuntimeError, subprocess.TimeoutExpired):
                    self._run(
                        str(self.bin_dir / "pg_ctl"), "-D", str(self.data), "-m", "immediate",
                        "-w", "stop", timeout_s=max(1.0, deadline - time.monotonic()),
                    )  # fmt: skip
                self.started = False
        finally:
            shutil.rmtree(self.root, ignore_errors=True)
