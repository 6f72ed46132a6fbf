"""The command line that opens MLflow's UI on the project's store, bound to 127.0.0.1 (this machine only)."""

from __future__ import annotations

import sys

from urbanexp.platform.errors import UrbanexpError
from urbanexp.platform.tracking import sqlite_path

UI_HOST = "127.0.0.1"  # the store holds checkpoints that load as code's inputs: never serve it to the network


def ui_arguments(tracking_uri: str, port: int = 5000) -> list[str]:
    """``python -m mlflow ui`` on ``tracking_uri`` (a database or file store) at 127.0.0.1:``port``; artifacts
    of an sqlite store are served from its ``mlartifacts`` folder, where the tracker keeps them."""
    if tracking_uri.startswith(("http://", "https://")):
        raise UrbanexpError(
            f"--tracking-uri {tracking_uri} is a tracking server: open it in a browser; "
            "`urbanexp ui` serves a local store (sqlite:///... or a folder)"
        )
    if not 1 <= port <= 65535:
        raise UrbanexpError(f"--port {port} is not a TCP port; give one from 1 to 65535 (default 5000)")
    args = [sys.executable, "-m", "mlflow", "ui", "--backend-store-uri", tracking_uri]
    database = sqlite_path(tracking_uri)
    if database is not None:
        args += ["--default-artifact-root", (database.parent / "mlartifacts").resolve().as_uri()]
    return [*args, "--host", UI_HOST, "--port", str(port)]
