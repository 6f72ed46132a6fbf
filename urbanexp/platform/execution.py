"""Ray start and stop: a local Ray started and stopped by the command, or an existing cluster."""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager

from urbanexp.platform.errors import UrbanexpError

# Workers build torch models and numpy arrays: one thread each, so N actors use N cores, not N².
WORKER_ENV = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "SDL_VIDEODRIVER": "offscreen"}


@contextmanager
def ray_session(address: str | None = None, num_cpus: int | None = None) -> Iterator[None]:
    """Join ``address`` (an existing cluster) or start a local Ray with ``num_cpus``; shut down what we started."""
    import ray

    if ray.is_initialized():
        yield
        return
    try:
        ray.init(
            address=address,
            num_cpus=None if address else num_cpus,
            include_dashboard=False,
            runtime_env={"env_vars": WORKER_ENV},
            logging_level="ERROR",
            log_to_driver=True,
        )
    except ConnectionError as exc:
        raise UrbanexpError(
            f"cannot join the Ray cluster at --address {address!r}: {exc}. "
            "Start one with `ray start --head` or leave --address out for a local Ray."
        ) from None
    try:
        yield
    finally:
        ray.shutdown()


def available_cpus() -> int:
    return max(os.cpu_count() or 1, 1)
