"""A throw-away PostgreSQL server for the platform's tests and load test: initdb into a temporary folder,
listen on a Unix socket only, trust authentication, stopped and removed on exit. As root it runs as the
``postgres`` user (the server refuses to run as root)."""
from __future__ import annotations

import contextlib
import glob
import os
import shutil
import subprocess
import tempfile
from pathlib import Path


def server_bin_dir() -> Path | None:
    """The folder of initdb, pg_ctl and postgres, or None when no server is installed."""
    for candidate in sorted(glob.glob("/usr/lib/postgresql/*/bin"), reverse=True) + \
            [str(Path(p).resolve().parent) for p in filter(None, [shutil.which("initdb")])]:
        if all(os.access(Path(candidate) / b, os.X_OK) for b in ("initdb", "pg_ctl", "postgres")):
            return Path(candidate)
    return None


@contextlib.contextmanager
def temporary_postgres(port: int = 54329):
    """Start a server; yields its DATABASE_URL (database ``postgres``, user ``postgres``)."""
    bindir = server_bin_dir()
    if bindir is None:
        raise RuntimeError("no PostgreSQL server binaries (apt-get install -y postgresql)")
    root = Path(tempfile.mkdtemp(prefix="pg-"))
    data, sock = root / "data", root / "sock"
    sock.mkdir()
    as_user = []
    if os.geteuid() == 0:
        shutil.chown(root, "postgres")
        shutil.chown(sock, "postgres")
        as_user = ["runuser", "-u", "postgres", "--"]
    run = lambda *cmd: subprocess.run([*as_user, *cmd], check=True, capture_output=True, text=True)  # noqa: E731
    try:
        run(str(bindir / "initdb"), "-D", str(data), "-A", "trust", "-U", "postgres", "-E", "UTF8", "--no-sync")
        run(str(bindir / "pg_ctl"), "-D", str(data), "-w", "-l", str(root / "log"), "-o",
            f"-k {sock} -c listen_addresses='' -p {port} -c fsync=off -c max_connections=200", "start")
        yield f"postgres://postgres@/postgres?host={sock}&port={port}"
    finally:
        subprocess.run([*as_user, str(bindir / "pg_ctl"), "-D", str(data), "-m", "fast", "-w", "stop"],
                       capture_output=True)
        shutil.rmtree(root, ignore_errors=True)
