"""One small registry: built-ins registered in code, plugins from an entry-point group."""

from __future__ import annotations

import warnings
from collections.abc import Iterator
from importlib.metadata import entry_points
from typing import Generic, TypeVar

from urbanexp.platform.errors import UnknownNameError

T = TypeVar("T")


class Registry(Generic[T]):
    """Maps names to factories; ``group`` names the entry-point group that plugins register under.

    Entry points are scanned when a name is missing or the names are listed, so a plugin installed
    while the process runs is found too; each entry point is loaded (or warned about) once.
    """

    def __init__(self, kind: str, group: str) -> None:
        self.kind = kind
        self.group = group
        self._items: dict[str, T] = {}
        self._seen_plugins: set[tuple[str, str]] = set()

    def register(self, name: str, item: T) -> T:
        if name in self._items and self._items[name] is not item:
            raise ValueError(f"{self.kind} '{name}' is registered twice")
        self._items[name] = item
        return item

    def get(self, name: str) -> T:
        if name not in self._items:
            self._load_plugins()
        if name not in self._items:
            raise UnknownNameError(self.kind, name, self._items)
        return self._items[name]

    def names(self) -> list[str]:
        self._load_plugins()
        return sorted(self._items)

    def names_of(self, item: T) -> list[str]:
        """Every name ``item`` itself is registered under (not those of its base classes)."""
        self._load_plugins()
        return sorted(name for name, registered in self._items.items() if registered is item)

    def __contains__(self, name: str) -> bool:
        if name not in self._items:
            self._load_plugins()
        return name in self._items

    def __iter__(self) -> Iterator[str]:
        return iter(self.names())

    def _load_plugins(self) -> None:
        for ep in entry_points(group=self.group):
            if (ep.name, ep.value) in self._seen_plugins:
                continue
            self._seen_plugins.add((ep.name, ep.value))
            try:
                self.register(ep.name, ep.load())
            except Exception as exc:  # a broken plugin is a warning, not a crash
                warnings.warn(f"{self.kind} plugin '{ep.name}' from {ep.value} failed to load: {exc}", stacklevel=2)
