"""File locks beside an sqlite tracking store: one around creating the store, one per suite run by a driver.

The locks are ``flock`` locks on files in ``<database>.locks/``: the kernel drops them when their process
ends, ``kill -9`` included, so a lock is never left behind by a crashed driver. A remote store (``http://…``)
has no such folder; there the server serializes its own schema and no suite lock is taken.
"""

from __future__ import annotations

import fcntl
import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from urbanexp.platform.errors import StoreError, UrbanexpError

SQLITE_PREFIX = "sqlite:///"


def sqlite_path(uri: str) -> Path | None:
    """The database file of an ``sqlite:///`` tracking URI; None for any other store."""
    return Path(uri[len(SQLITE_PREFIX) :]) if uri.startswith(SQLITE_PREFIX) else None


def lock_folder(database: Path) -> Path:
    """``<database>.locks/`` beside the database file (created here)."""
    folder = database.with_name(database.name + ".locks")
    if not database.parent.is_dir():
        raise UrbanexpError(
            f"the folder of the tracking store {database} does not exist; create it or give another --tracking-uri"
        )
    try:
        folder.mkdir(exist_ok=True)
    except OSError as exc:
        raise _unwritable(folder, exc) from None
    return folder


def check_writable(database: Path) -> None:
    """Raise a StoreError (one line) now if the lock files beside an existing store cannot be written (a read-only
    filesystem, say), before a command prints or runs anything."""
    path = lock_folder(database) / "store"
    try:
        os.close(os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644))
    except OSError as exc:
        raise _unwritable(path, exc) from None


def _unwritable(path: Path, exc: OSError) -> StoreError:
    return StoreError(
        f"cannot write the lock file {path} beside the tracking store ({exc.strerror}): urbanexp writes to the store's "
        "folder even to build a report (it logs the report there); make the folder writable or copy the store "
        "somewhere writable and give that --tracking-uri"
    )


@contextmanager
def _flock(path: Path, blocking: bool) -> Iterator[bool]:
    """Hold an exclusive flock on ``path``; yields False (holding nothing) when not blocking and it is taken."""
    try:
        fd = os.open(
            path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644
        )  # not inherited: Ray's processes must not hold it
    except OSError as exc:
        raise _unwritable(path, exc) from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | (0 if blocking else fcntl.LOCK_NB))
        except BlockingIOError:
            yield False
            return
        yield True
    finally:
        os.close(fd)  # closing drops the lock


@contextmanager
def store_lock(uri: str) -> Iterator[None]:
    """While inside, no other process creates the sqlite store ``uri`` or its experiment (MLflow's schema
    creation is not safe against a second process doing the same: "duplicate column name")."""
    database = sqlite_path(uri)
    if database is None:
        yield
        return
    with _flock(lock_folder(database) / "store", blocking=True):
        yield


@contextmanager
def suite_lock(uri: str, suite_id: str, suite_name: str) -> Iterator[None]:
    """While inside, this process is the only driver of suite ``suite_id`` on the sqlite store ``uri``: so a run
    of the suite that is left RUNNING belongs to a driver that was killed. A second driver fails at once."""
    database = sqlite_path(uri)
    if database is None:
        yield
        return
    path = lock_folder(database) / f"suite-{suite_id}"
    with _flock(path, blocking=False) as held:
        if not held:
            raise UrbanexpError(
                f"suite '{suite_name}' is being run by another urbanexp process on the store {database} "
                f"(it holds {path}); wait for it to finish, or run it against another --tracking-uri"
            )
        yield
