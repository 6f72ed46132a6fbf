"""Checks that run before any job: the tracking store can be reached and read, the output folder can be written.

A suite that fails on these after an hour of training loses the hour; a server that does not answer
must not hang the command in MLflow's retries. Each check raises one line: a ConfigError (exit 2) for a
value the user gave that cannot work, a StoreError (exit 1) for a store that is down or damaged.
"""

from __future__ import annotations

import os
import sqlite3
import urllib.error
import urllib.request
from pathlib import Path
from urllib.parse import urlparse

from urbanexp.platform.errors import ConfigError, StoreError
from urbanexp.platform.locks import check_writable
from urbanexp.platform.tracking import artifact_root, sqlite_path

PROBE_SECONDS = 5.0  # how long a tracking server has to answer its /health probe
# The stores MLflow's client accepts (a plain path is a file store).
SCHEMES = ("sqlite", "http", "https", "file", "postgresql", "mysql", "mssql", "databricks")


def check_tracking_uri(uri: str, must_exist: bool = False, writable: bool = True) -> str:
    """``uri`` when MLflow can use it: a known scheme, an http server that answers within PROBE_SECONDS, an
    sqlite file that is an intact database (or, unless ``must_exist``, can be created) and, if ``writable``,
    whose folder takes its lock files (urbanexp ui only reads: it passes False)."""
    scheme = urlparse(uri).scheme
    if scheme not in SCHEMES and not (len(scheme) <= 1 and uri):  # "" or a Windows drive letter: a path
        raise ConfigError(
            f"tracking URI {uri!r} (--tracking-uri, else $MLFLOW_TRACKING_URI): unknown scheme '{scheme}://'; give "
            "sqlite:///PATH (a local file), "
            "http://HOST:PORT (an mlflow server), file:///PATH, or a postgresql/mysql/mssql database URI"
        )
    if scheme in ("http", "https"):
        _probe_server(uri)
    database = sqlite_path(uri)
    if database is not None:
        _check_sqlite(uri, database, must_exist)
        if writable and database.exists():
            check_writable(database)
    return uri


def check_output_dir(path: str | Path, option: str, tracking_uri: str | None = None) -> Path:
    """``path`` as a folder that exists and is writable, or can be created (nothing is created here); with an
    sqlite ``tracking_uri``, also outside that store's artifact folder (a report written there would overwrite
    the artifacts it is read from, or itself)."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ConfigError(f"{option} '{path}' is a file; give a folder (it is created if missing)")
    database = sqlite_path(tracking_uri) if tracking_uri else None
    if database is not None:
        root = artifact_root(database).resolve()
        if path.resolve() == root or root in path.resolve().parents:
            raise ConfigError(
                f"{option} '{path}' is inside the tracking store's artifact folder {root}; give a folder outside it "
                "(the report is logged into the store by itself)"
            )
    existing = next(p for p in (path, *path.absolute().parents) if p.exists())
    if not existing.is_dir():
        raise ConfigError(f"{option} '{path}': '{existing}' is a file, so the folder cannot be created; give another")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise ConfigError(f"{option} '{path}': '{existing}' is not writable by this user; give another folder")
    return path


def _probe_server(uri: str) -> None:
    url = uri.rstrip("/") + "/health"
    try:
        with urllib.request.urlopen(url, timeout=PROBE_SECONDS) as response:
            status = response.status
    except urllib.error.HTTPError as exc:
        status = exc.code
    except (urllib.error.URLError, OSError) as exc:
        reason = getattr(exc, "reason", exc)
        raise StoreError(
            f"no MLflow tracking server answers at {uri} within {PROBE_SECONDS:g} s ({reason}); start one "
            "(`mlflow server`, docs/cluster.md) or pass another --tracking-uri"
        ) from None
    if status != 200:
        raise StoreError(
            f"{uri} answered HTTP {status} on /health: it is not an MLflow tracking server, or not a healthy one; "
            "check the URL (the server's root, e.g. http://HOST:5000)"
        )


def _check_sqlite(uri: str, database: Path, must_exist: bool) -> None:
    if not database.exists():
        if must_exist:
            raise ConfigError(f"no tracking store at {uri}; run `urbanexp run-suite` first or pass --tracking-uri")
        check_output_dir(database.parent, "--tracking-uri folder")
        return
    if not database.is_file():
        raise ConfigError(f"--tracking-uri {uri}: '{database}' is not a file; give the path of an sqlite database")
    try:
        connection = sqlite3.connect(f"file:{database}?mode=ro", uri=True)
        try:
            (result,) = connection.execute("PRAGMA quick_check(1)").fetchone()
        finally:
            connection.close()
    except sqlite3.DatabaseError as exc:
        result = str(exc)
    if result != "ok":
        raise StoreError(
            f"the tracking store {database} is damaged (sqlite: {result}); restore it from a backup, "
            "or pass another --tracking-uri for a new store"
        )
