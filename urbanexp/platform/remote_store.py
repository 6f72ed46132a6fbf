"""A tracking server as a dependency that can fail: bounded requests, a bounded wait, then one line.

MLflow's client, left to its defaults, retries a request to a server that died for about 12 minutes (7 retries
with a growing back-off, 120 s each), silently, then raises a long traceback. For an ``http(s)://`` store the
Tracker's client is a ``GuardedClient``: each request gives up after REQUEST_TIMEOUT_S with at most
REQUEST_RETRIES of MLflow's own retries (``HTTP_SETTINGS``, unless the user set them); a request that cannot
reach the server is tried again every RETRY_EVERY_S for up to SERVER_WAIT_S in all, said once through
``notify``; then the command stops with a StoreError naming the server, and every later call fails at once (so
the clean-up of a stopped suite does not wait again). A rerun of the same command resumes, as after Ctrl-C.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from typing import Any

from urbanexp.platform.errors import StoreError

REQUEST_TIMEOUT_S = 5  # [s] per request
REQUEST_RETRIES = 1  # MLflow's own retries of one request (connection errors and HTTP 429/5xx)
SERVER_WAIT_S = 60.0  # [s] in all that a driver waits for a server that stopped answering (URBANEXP_SERVER_WAIT_S)
RETRY_EVERY_S = 5.0  # [s]
HTTP_SETTINGS = {
    "MLFLOW_HTTP_REQUEST_TIMEOUT": str(REQUEST_TIMEOUT_S),
    "MLFLOW_HTTP_REQUEST_MAX_RETRIES": str(REQUEST_RETRIES),
    "MLFLOW_HTTP_REQUEST_BACKOFF_FACTOR": "1",
}


def is_remote(uri: str) -> bool:
    return uri.startswith(("http://", "https://"))


def bound_http_requests() -> None:
    """MLflow's HTTP timeout and retries set to HTTP_SETTINGS where the user has not set them."""
    for name, value in HTTP_SETTINGS.items():
        os.environ.setdefault(name, value)


def unreachable(exc: BaseException) -> str | None:
    """Why a request failed if it never got an answer from the server (refused, reset, timed out); else None."""
    import requests
    from mlflow.exceptions import MlflowException

    if isinstance(exc, requests.exceptions.ConnectionError | requests.exceptions.Timeout):
        return type(exc).__name__
    if isinstance(exc, MlflowException):
        text = str(exc)
        if "failed with exception" in text and any(
            word in text for word in ("Max retries exceeded", "Connection", "timed out", "Timeout")
        ):
            return "no answer: " + text.split("failed with exception", 1)[1].strip().split("(Caused by")[0][:120]
    return None


class GuardedClient:
    """An MlflowClient whose every call waits a bounded time for a server that stopped answering, then raises
    a StoreError (one line); other errors pass through as they are."""

    def __init__(self, client, uri: str, notify: Callable[[str], None] | None = None) -> None:
        self._client, self._uri = client, uri
        self.wait_s = float(os.environ.get("URBANEXP_SERVER_WAIT_S", SERVER_WAIT_S))
        self.notify = notify or (lambda _line: None)
        self._down: str | None = None  # why the server was given up on

    def __getattr__(self, name: str) -> Any:
        attribute = getattr(self._client, name)
        if not callable(attribute):
            return attribute

        def guarded(*args, **kwargs):
            return self._call(attribute, name, args, kwargs)

        return guarded

    def _call(self, method, name: str, args: tuple, kwargs: dict):
        if self._down is not None:
            raise self._stopped(self._down)
        started, said = time.monotonic(), False
        while True:
            try:
                return method(*args, **kwargs)
            except Exception as exc:
                why = unreachable(exc)
                if why is None:
                    raise
                waited = time.monotonic() - started
                if waited + RETRY_EVERY_S > self.wait_s:
                    self._down = why
                    raise self._stopped(why) from None
                if not said:
                    self.notify(
                        f"the tracking server {self._uri} does not answer ({why}); waiting up to "
                        f"{self.wait_s:g} s for it to come back"
                    )
                    said = True
                time.sleep(RETRY_EVERY_S)

    def _stopped(self, why: str) -> StoreError:
        return StoreError(
            f"the tracking server {self._uri} stopped answering ({why}) and did not come back within "
            f"{self.wait_s:g} s; start it again, then rerun the same command to resume"
        )
