"""Ray start and stop: a local Ray started and stopped by the command, or an existing cluster; SIGTERM as Ctrl-C."""

from __future__ import annotations

import os
import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager, nullcontext

from urbanexp.platform import reaper
from urbanexp.platform.errors import UrbanexpError
from urbanexp.platform.numerics import ONEDNN_ISA_VARIABLE, pin_onednn_isa

# Workers build torch models and numpy arrays: one thread each, so N actors use N cores, not N².
WORKER_ENV = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "SDL_VIDEODRIVER": "offscreen"}


# A local Ray listens on loopback only: its ports accept tasks (code) from whoever can reach them.
LOOPBACK = "127.0.0.1"


class Terminated(KeyboardInterrupt):
    """SIGTERM arrived (a batch scheduler, a preemption): stopped like Ctrl-C, so the same cleanup runs."""


class SigtermWatch:
    """Whether SIGTERM arrived inside ``sigterm_as_interrupt`` (Ray may turn the stop into its own exception), and
    a stop that waits for the end of a store write (``stops_held``)."""

    received = False
    active: SigtermWatch | None = None  # the watch of the current ``sigterm_as_interrupt``, if any
    held = 0  # depth of ``stops_held`` in the main thread
    pending: type[BaseException] | None = None  # the stop that arrived while held

    def _raise(self, signum, frame) -> None:
        self.received = True
        signal.signal(signal.SIGTERM, signal.SIG_IGN)  # one stop: a repeated SIGTERM must not cut the cleanup short
        if SigtermWatch.held:
            self.pending = Terminated
            return
        raise Terminated

    def _interrupt(self, signum, frame) -> None:
        if SigtermWatch.held and self.pending is None:  # a second Ctrl-C does not wait
            self.pending = KeyboardInterrupt
            return
        raise KeyboardInterrupt


@contextmanager
def sigterm_as_interrupt() -> Iterator[SigtermWatch]:
    """While inside, SIGTERM raises ``Terminated`` in the main thread (Ctrl-C its KeyboardInterrupt), except inside
    ``stops_held``, whose end they wait for; the previous handlers come back after."""
    watch = SigtermWatch()
    if threading.current_thread() is not threading.main_thread():  # only the main thread may set handlers
        yield watch
        return
    previous = signal.signal(signal.SIGTERM, watch._raise)
    previous_int = signal.getsignal(signal.SIGINT)
    if previous_int is signal.default_int_handler:  # a handler someone else set stays theirs
        signal.signal(signal.SIGINT, watch._interrupt)
    SigtermWatch.active = watch
    try:
        yield watch
    finally:
        SigtermWatch.active = None
        signal.signal(signal.SIGTERM, previous)
        if previous_int is signal.default_int_handler:
            signal.signal(signal.SIGINT, previous_int)


@contextmanager
def stops_held() -> Iterator[None]:
    """While inside, a SIGTERM or Ctrl-C that ``sigterm_as_interrupt`` watches waits, and is raised at the end.

    For writes to an sqlite store: a stop raised in the middle of a commit left the database locked, so the
    cleanup that marks the runs KILLED failed with "database is locked" and the suite run stayed RUNNING.
    """
    watch = SigtermWatch.active
    if watch is None or threading.current_thread() is not threading.main_thread():
        yield
        return
    SigtermWatch.held += 1
    try:
        yield
    finally:
        SigtermWatch.held -= 1
        if not SigtermWatch.held and watch.pending is not None:
            stop, watch.pending = watch.pending, None
            raise stop


def stopped_on_purpose(exc: BaseException) -> bool:
    """Whether ``exc`` ends a run that was stopped on purpose: Ctrl-C, or SIGTERM, also when the signal went to
    the whole process group and Ray's workers died first, so that the stop arrives as a Ray error."""
    watch = SigtermWatch.active
    return isinstance(exc, KeyboardInterrupt) or (watch is not None and watch.received)


@contextmanager
def loopback_only() -> Iterator[None]:
    """While inside, a Ray started here takes 127.0.0.1 as its node address, so its servers listen on loopback.

    Ray turns a loopback ``_node_ip_address`` into the machine's address (other nodes must reach it), except
    where clusters are off, as on macOS; that switch is read once at import (RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER),
    so it is set on the module for this start only: a later ``--address`` join gets a reachable address again.
    """
    from ray._private import ray_constants

    before = ray_constants.ENABLE_RAY_CLUSTER
    ray_constants.ENABLE_RAY_CLUSTER = False
    try:
        yield
    finally:
        ray_constants.ENABLE_RAY_CLUSTER = before


@contextmanager
def ray_session(address: str | None = None, num_cpus: int | None = None, num_gpus: int | None = None) -> Iterator[None]:
    """Join ``address`` (an existing cluster) or start a local Ray with ``num_cpus`` (and ``num_gpus``: declared,
    for tests of placement; None: Ray counts the machine's); shut down what we started.

    A local Ray's processes carry this driver's mark and a reaper kills them when the driver ends, kill -9
    included; leftovers of an earlier driver whose reaper died too are stopped first (``platform/reaper.py``).
    """
    import ray

    if ray.is_initialized():
        yield
        return
    on_main_thread = threading.current_thread() is threading.main_thread()
    sigterm = signal.getsignal(signal.SIGTERM) if on_main_thread else None
    watcher = None
    if address is None:
        reaper.stop_orphans()
        token = reaper.owner_token()
        watcher = reaper.start_reaper(token)
        os.environ[reaper.OWNER_ENV] = token  # inherited by every process ray.init starts, and theirs
    try:
        with nullcontext() if address else loopback_only():
            ray.init(
                address=address,
                num_cpus=None if address else num_cpus,
                num_gpus=None if address else num_gpus,
                include_dashboard=False,
                runtime_env={"env_vars": {**WORKER_ENV, ONEDNN_ISA_VARIABLE: pin_onednn_isa()}},
                **({} if address else {"_node_ip_address": LOOPBACK}),
                logging_level="ERROR",
                log_to_driver=True,
            )
    except ConnectionError as exc:
        raise UrbanexpError(
            f"cannot join the Ray cluster at --address {address!r}: {exc}. "
            "Start one with `ray start --head` or leave --address out for a local Ray."
        ) from None
    finally:
        os.environ.pop(reaper.OWNER_ENV, None)  # the driver's later subprocesses are not Ray's
        if sigterm is not None:  # ray.init installs its own SIGTERM handler (sys.exit); the caller's stays in force
            signal.signal(signal.SIGTERM, sigterm)
    if watcher is not None:
        reaper.watch_session(watcher, token, ray._private.worker._global_node.get_session_dir_path())
    try:
        yield
    finally:
        ray.shutdown()
        if watcher is not None:  # sets the reaper off: whatever ray.shutdown left behind is killed
            watcher.stdin.close()
            watcher.wait(timeout=30)


def available_cpus() -> int:
    return max(os.cpu_count() or 1, 1)
