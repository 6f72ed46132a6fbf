"""No process of a local Ray outlives the driver that started it, also when the driver is killed (kill -9).

Before the driver starts a local Ray it puts ``URBANEXP_RAY_OWNER=<its pid>.<its start time>`` in its
environment, so every process Ray starts (GCS, raylet, agents, workers) starts with that mark, and it
starts a reaper: this file run as a script, in a session of its own, that waits until the pipe from the
driver closes (at the driver's exit, whatever ends it) and then kills every process of that driver's Ray.
Some of Ray's Python processes overwrite their environment with their process title, so a process also
counts as the driver's when it holds a file in the Ray session folder that the driver sent down the pipe
once Ray was up (Ray's processes keep their logs there open); the driver also leaves its token in that
folder (``urbanexp-owner``). At each start the driver stops the processes of earlier drivers that are
gone (in case a reaper was killed along with its driver) and takes their session folders off its list. Linux
only (``/proc``).

Stdlib only: the reaper runs as ``python reaper.py TOKEN`` without importing urbanexp.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

OWNER_ENV = "URBANEXP_RAY_OWNER"
OWNER_FILE = "urbanexp-owner"  # in a Ray session folder: the token of the driver that started that Ray
PROC = Path("/proc")
RAY_SESSIONS = Path("/tmp/ray")  # where a local Ray puts its session folders (Ray's default)


def start_time(pid: int) -> str | None:
    """The process's start time [clock ticks since boot], which tells it from a later one with the same pid."""
    try:
        stat = (PROC / str(pid) / "stat").read_text()
    except OSError:
        return None
    return stat.rsplit(")", 1)[1].split()[19]  # field 22; the fields before it include the name, which may hold ")"


def owner_token(pid: int | None = None) -> str:
    pid = os.getpid() if pid is None else pid
    return f"{pid}.{start_time(pid)}"


def owner_alive(token: str) -> bool:
    pid, _, started = token.partition(".")
    return pid.isdigit() and start_time(int(pid)) == started


def marked_processes(name: str = OWNER_ENV) -> dict[int, str]:
    """pid -> value of the environment variable ``name`` as the process was started, for every process that
    has it (other users' processes cannot be read and are left out)."""
    prefix = f"{name}=".encode()
    found = {}
    for entry in PROC.iterdir() if PROC.is_dir() else ():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            environ = (entry / "environ").read_bytes()
        except OSError:
            continue
        for item in environ.split(b"\0"):
            if item.startswith(prefix):
                found[int(entry.name)] = item[len(prefix) :].decode(errors="replace")
                break
    return found


def holding_files_in(folders: list[str]) -> set[int]:
    """The processes (of this user) with a file open under one of ``folders``."""
    prefixes = tuple(f.rstrip("/") + "/" for f in folders)
    found = set()
    for entry in PROC.iterdir() if prefixes and PROC.is_dir() else ():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            links = [os.readlink(fd) for fd in (entry / "fd").iterdir()]
        except OSError:
            continue
        if any(link.startswith(prefixes) for link in links):
            found.add(int(entry.name))
    return found


def kill_marked(tokens: set[str], sessions: list[str] = (), timeout: float = 10.0) -> tuple[int, bool]:
    """SIGKILL every process marked with one of ``tokens`` or holding a file in one of the Ray ``sessions`` until
    none is left (a dying raylet may start one more); returns how many were killed and whether none is left."""
    drivers = {int(t.partition(".")[0]) for t in tokens}  # the driver holds Ray's files too: not Ray's to stop
    killed: set[int] = set()
    deadline, empty_passes = time.monotonic() + timeout, 0
    while time.monotonic() < deadline:
        pids = {pid for pid, value in marked_processes().items() if value in tokens} | holding_files_in(list(sessions))
        pids -= drivers
        empty_passes = 0 if pids else empty_passes + 1
        if empty_passes == 2:  # twice: a process forked but not yet exec'd shows its parent's environment
            return len(killed), True
        for pid in pids:
            try:
                os.kill(pid, signal.SIGKILL)
                killed.add(pid)
            except ProcessLookupError:
                pass
        time.sleep(0.1)
    return len(killed), False


def stop_orphans() -> int:
    """Kill the processes of local Rays whose driver is gone; returns how many.

    All of them in one sweep of ``/proc``; once none is left, the ``urbanexp-owner`` files of those drivers'
    session folders are removed, so that the next start does not look at them again (without that, each start
    paid for every session any earlier driver had left in /tmp/ray: 11 s for 266 folders)."""
    sessions: dict[str, list[str]] = {}
    for owner in RAY_SESSIONS.glob(f"session_*/{OWNER_FILE}"):
        try:
            sessions.setdefault(owner.read_text().strip(), []).append(str(owner.parent))
        except OSError:
            continue
    tokens = {value for value in marked_processes().values()} | set(sessions)
    gone = {t for t in tokens if not owner_alive(t)}
    if not gone:
        return 0
    folders = [folder for t in gone for folder in sessions.get(t, [])]
    killed, clean = kill_marked(gone, folders)
    if clean:
        for folder in folders:
            (Path(folder) / OWNER_FILE).unlink(missing_ok=True)
    return killed


def watch_session(watcher: subprocess.Popen, token: str, session: str) -> None:
    """Tell the reaper (and a later driver's ``stop_orphans``) which Ray session folder is ``token``'s."""
    (Path(session) / OWNER_FILE).write_text(token)
    watcher.stdin.write(f"{session}\n".encode())
    watcher.stdin.flush()


def start_reaper(token: str) -> subprocess.Popen:
    """The reaper of ``token``'s processes; close its stdin (or let the driver die) to set it off."""
    env = {k: v for k, v in os.environ.items() if k != OWNER_ENV}  # it must not carry the mark it kills
    return subprocess.Popen(
        [sys.executable, str(Path(__file__).resolve()), token],
        stdin=subprocess.PIPE,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env=env,
        start_new_session=True,  # a signal to the driver's process group (Ctrl-C, kill -- -PGID) leaves it alive
    )


if __name__ == "__main__":
    told = sys.stdin.buffer.read().decode()  # returns at EOF: the driver closed the pipe or is gone
    kill_marked({sys.argv[1]}, [line for line in told.splitlines() if line])
