"""String registries for the names users type (scenarios, methods, objectives, encoders).

A lookup of an unknown name raises :class:`~rlpomcp.errors.UsageError` listing the valid names, so the
CLI can print it as one line. Entries may be given lazily as ``"module:attribute"`` strings so that
registering a name never imports heavy dependencies (Ray, torch) until it is used.

Layer 1 of :data:`rlpomcp.layers.LAYERS`: may import its own package and the layers below (``rlpomcp``,
``errors``, ``layers``); never a layer above.
"""

from __future__ import annotations

import importlib
from collections.abc import Iterator
from typing import Any, Generic, TypeVar

from rlpomcp.errors import UsageError

T = TypeVar("T")


class Registry(Generic[T]):
    """A name -> object map whose lookup error lists the known names."""

    def __init__(self, kind: str) -> None:
        self.kind = kind
        self._entries: dict[str, T | str] = {}
        self._help: dict[str, str] = {}

    def register(self, name: str, entry: T | str, help: str = "") -> None:
        """Add ``name``; ``entry`` is the object or a lazy ``"module:attribute"`` path."""
        if name in self._entries:
            raise ValueError(f"{self.kind} {name!r} is registered twice")
        self._entries[name] = entry
        self._help[name] = help

    def get(self, name: str) -> T:
        """Return the entry for ``name``, importing it if it was registered lazily."""
        if name not in self._entries:
            raise UsageError(f"unknown {self.kind} {name!r}; known {self.kind}s: {', '.join(self.names())}")
        entry = self._entries[name]
        if isinstance(entry, str):
            module, _, attr = entry.partition(":")
            entry = getattr(importlib.import_module(module), attr)
            self._entries[name] = entry
        return entry  # type: ignore[return-value]

    def help(self, name: str) -> str:
        """One-line description of ``name``."""
        self.get(name)
        return self._help[name]

    def names(self) -> list[str]:
        """Registered names in registration order."""
        return list(self._entries)

    def __contains__(self, name: object) -> bool:
        return name in self._entries

    def __iter__(self) -> Iterator[str]:
        return iter(self._entries)


def choose(kind: str, value: Any, allowed: list[str] | tuple[str, ...]) -> Any:
    """Validate ``value`` against ``allowed``; raise a UsageError naming the choices otherwise."""
    if value not in allowed:
        raise UsageError(f"unknown {kind} {value!r}; choose one of: {', '.join(allowed)}")
    return value
