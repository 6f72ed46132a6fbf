"""The processes a driver's Ray starts die with the driver, kill -9 included (real processes, no Ray)."""

import os
import signal
import subprocess
import sys
import time

from urbanexp.platform import reaper

# A stand-in driver: marks its environment as ray_session does, starts a reaper and a marked child (as
# ray.init starts the GCS and raylet), then waits to be killed.
DRIVER = """
import os, subprocess, sys, time
from urbanexp.platform import reaper
token = reaper.owner_token()
{start}
child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(120)"],
                         env={{**os.environ, reaper.OWNER_ENV: token}})
print(child.pid, flush=True)
time.sleep(120)
"""


def start_driver(with_reaper: bool):
    start = "watcher = reaper.start_reaper(token)" if with_reaper else ""
    driver = subprocess.Popen([sys.executable, "-c", DRIVER.format(start=start)], stdout=subprocess.PIPE, text=True)
    child = int(driver.stdout.readline())
    deadline = time.monotonic() + 15
    while reaper.marked_processes().get(child) is None:  # until the child has exec'd (before, /proc shows the parent's)
        assert time.monotonic() < deadline, "the child never showed its mark"
        time.sleep(0.05)
    assert alive(child) and reaper.marked_processes()[child] == reaper.owner_token(driver.pid)
    return driver, child


def alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"  # a zombie has ended
    except OSError:
        return False


def wait_dead(pid: int, seconds: float = 15.0) -> None:
    deadline = time.monotonic() + seconds
    while alive(pid):
        assert time.monotonic() < deadline, f"process {pid} still alive after {seconds} s"
        time.sleep(0.1)


def test_the_reaper_kills_a_killed_drivers_processes():
    driver, child = start_driver(with_reaper=True)
    os.kill(driver.pid, signal.SIGKILL)
    driver.wait()
    wait_dead(child)


def test_the_next_start_stops_what_a_killed_driver_left_without_a_reaper():
    driver, child = start_driver(with_reaper=False)
    reaper.stop_orphans()
    assert alive(child)  # its driver is alive: the child is not an orphan
    os.kill(driver.pid, signal.SIGKILL)
    driver.wait()
    assert alive(child)  # nobody reaped it
    assert reaper.stop_orphans() >= 1
    wait_dead(child)


def test_a_start_takes_gone_drivers_sessions_off_its_list_and_keeps_live_ones(tmp_path, monkeypatch):
    monkeypatch.setattr(reaper, "RAY_SESSIONS", tmp_path)
    live = reaper.owner_token()
    tokens = {"session_a": "4194305.1", "session_b": "4194305.1", "session_c": "4194306.7", "session_live": live}
    for folder, token in tokens.items():  # pids above Linux's pid_max: those drivers are gone
        (tmp_path / folder).mkdir()
        (tmp_path / folder / reaper.OWNER_FILE).write_text(token)
    assert reaper.stop_orphans() == 0  # none of their processes is left to kill
    assert sorted(p.parent.name for p in tmp_path.glob(f"*/{reaper.OWNER_FILE}")) == ["session_live"]
    assert {p.name for p in tmp_path.iterdir()} == set(tokens)  # Ray's folders stay; only our mark goes
