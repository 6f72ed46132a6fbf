"""The error family that the CLI turns into one readable line: exit 2 for a user mistake, 1 for the environment."""

from __future__ import annotations

import difflib
from collections.abc import Iterable


class UrbanexpError(Exception):
    """A mistake in what the user asked for; the message says what was given, what is allowed and how to fix it."""

    exit_code = 2


class ConfigError(UrbanexpError):
    """A config value or key that does not validate."""


class UnknownNameError(UrbanexpError):
    """A name (suite, agent, scenario) that no registry knows."""

    def __init__(self, kind: str, name: str, known: Iterable[str], hint: str = "") -> None:
        known = sorted(known)
        close = difflib.get_close_matches(name, known, n=1)
        suggestion = f" Did you mean '{close[0]}'?" if close else ""
        message = f"unknown {kind} '{name}'; known {kind}s: {', '.join(known) or '(none)'}.{suggestion}"
        super().__init__(message + (f" {hint}" if hint else ""))
        self.name = name
        self.known = known


class StoreError(UrbanexpError):
    """The tracking store, its artifacts or a file read from it cannot be reached or read: a failure of the
    environment the command runs in, not of what the user asked for, so the CLI exits 1."""

    exit_code = 1


class WorkerFailedError(UrbanexpError):
    """A rollout worker kept dying (the machine, not the suite, is at fault): one line, exit code 1."""

    exit_code = 1
