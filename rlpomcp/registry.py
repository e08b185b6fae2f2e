"""String registries for the names users type (scenarios, methods, objectives, encoders), and the one
dict -> dataclass loader (:func:`load_dataclass`: the keys of a settings dict are names users type too).

A lookup of an unknown name raises :class:`~rlpomcp.errors.UsageError` listing the valid names, so the
CLI can print it as one line. Entries may be given lazily as ``"module:attribute"`` strings so that
registering a name never imports heavy dependencies (Ray, torch) until it is used.

Layer 1 of :data:`rlpomcp.layers.LAYERS`: may import its own package and the layers below (``rlpomcp``,
``errors``, ``layers``); never a layer above.
"""

from __future__ import annotations

import dataclasses
import importlib
import math
import typing
from collections.abc import Callable, Collection, Iterator, Mapping
from typing import Any, Generic, TypeVar

from rlpomcp.errors import UsageError

T = TypeVar("T")


class Registry(Generic[T]):
    """A name -> object map whose lookup error lists the known names."""

    def __init__(self, kind: str, loader: Callable[[], None] | None = None) -> None:
        self.kind = kind
        self._entries: dict[str, T | str] = {}
        self._help: dict[str, str] = {}
        self._loader = loader

    def _load(self) -> None:
        """Run the loader (once, before the first lookup): it registers the entries from above."""
        if self._loader is not None:
            loader, self._loader = self._loader, None
            loader()

    def register(self, name: str, entry: T | str, help: str = "") -> None:
        """Add ``name``; ``entry`` is the object or a lazy ``"module:attribute"`` path."""
        if name in self._entries:
            raise ValueError(f"{self.kind} {name!r} is registered twice")
        self._entries[name] = entry
        self._help[name] = help

    def get(self, name: str) -> T:
        """Return the entry for ``name``, importing it if it was registered lazily."""
        self._load()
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
        self._load()
        return list(self._entries)

    def __contains__(self, name: object) -> bool:
        self._load()
        return name in self._entries

    def __iter__(self) -> Iterator[str]:
        self._load()
        return iter(self._entries)


def choose(kind: str, value: Any, allowed: list[str] | tuple[str, ...]) -> Any:
    """Validate ``value`` against ``allowed``; raise a UsageError naming the choices otherwise."""
    if value not in allowed:
        raise UsageError(f"unknown {kind} {value!r}; choose one of: {', '.join(allowed)}")
    return value


def check_keys(cls: type, raw: Mapping[str, Any], where: str) -> None:
    """UsageError naming ``where.key`` and the known keys if ``raw`` has a key dataclass ``cls`` lacks."""
    known = [f.name for f in dataclasses.fields(cls) if f.init]
    unknown = [k for k in raw if k not in known]
    if unknown:
        keys = ", ".join(f"{where}.{k}" for k in unknown)
        raise UsageError(f"unknown key {keys}; known keys of {where}: {', '.join(known)}")


def _plain_type(hint: Any) -> Any:
    """``int``/``float``/``str``/``bool``/``dict``/``tuple``/``list`` for a field's type hint (the origin of
    ``dict[str, Any]``, ``tuple[str, ...]``), None for what is not one of them (a union, ``Any``)."""
    origin = typing.get_origin(hint) or hint
    return origin if origin in (int, float, str, bool, dict, tuple, list) else None


def setting(
    default: Any = dataclasses.MISSING,
    *,
    default_factory: Any = dataclasses.MISSING,
    minimum: float | None = None,
    above: float | None = None,
    parse: Callable[[Any, str], Any] | None = None,
) -> Any:
    """A dataclass field with the bounds :func:`load_dataclass` checks (``typed=True``) when it reads the
    field from a file: ``minimum`` (``value >= minimum``), ``above`` (``value > above``), or ``parse``, a
    function of the raw value and its ``where.key`` name that returns the value (or raises UsageError)."""
    metadata = {k: v for k, v in (("minimum", minimum), ("above", above), ("parse", parse)) if v is not None}
    return dataclasses.field(default=default, default_factory=default_factory, metadata=metadata)


def check_types(cls: type, raw: Mapping[str, Any], where: str) -> dict[str, Any]:
    """UsageError naming ``where.key`` for a value of the wrong JSON/YAML type for dataclass ``cls``'s field:
    a bool where a number is wanted (or the reverse), a string for a number, a number that is not finite
    (``.inf``, ``.nan``), a non-integer for an integer, a scalar for a list or mapping, a list whose items
    are not of the field's item type, a value outside the field's :func:`setting` bounds. Fields typed
    otherwise (unions, ``Any``) are left to the dataclass.

    Returns the values in the field's type: an integral number for an ``int`` field as an int, a list
    for a ``tuple`` field as a tuple (a scalar as a one-item tuple: YAML's ``objectives: ei``), a field
    with a ``parse`` function as what it returns.
    """
    hints = typing.get_type_hints(cls)
    meta = {f.name: f.metadata for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    values = dict(raw)
    for key, value in raw.items():
        name = f"{where}.{key}"
        info = meta.get(key, {})
        if "parse" in info:
            values[key] = info["parse"](value, name)
            continue
        hint = hints.get(key)
        kind = _plain_type(hint)
        if kind is None:
            continue
        if kind is bool:
            if not isinstance(value, bool):
                raise UsageError(f"{name}={value!r} must be true or false")
        elif kind in (int, float):
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise UsageError(f"{name}={value!r} must be a number")
            if not math.isfinite(value):
                raise UsageError(f"{name}={value!r} must be a finite number")
            if kind is int:
                if int(value) != value:
                    raise UsageError(f"{name}={value!r} must be an integer")
                value = values[key] = int(value)
            if "minimum" in info and value < info["minimum"]:
                raise UsageError(f"{name}={value} must be >= {info['minimum']:g}")
            if "above" in info and value <= info["above"]:
                raise UsageError(f"{name}={value} must be > {info['above']:g}")
        elif kind is str:
            if not isinstance(value, str):
                raise UsageError(f"{name}={value!r} must be a string")
        elif kind is dict:
            if not isinstance(value, Mapping):
                raise UsageError(f"{name}={value!r} must be a mapping")
        elif kind is tuple and not isinstance(value, (list, tuple, Mapping)):
            values[key] = (value,)
        elif not isinstance(value, (list, tuple)):
            raise UsageError(f"{name}={value!r} must be a list")
        else:
            item = _plain_type(next(iter(typing.get_args(hint)), None))
            if item is str and not all(isinstance(v, str) for v in value):
                raise UsageError(f"{name}={list(value)!r} must be a list of strings")
            if kind is tuple:
                values[key] = tuple(value)
    return values


def load_dataclass(
    cls: type[T],
    raw: Mapping[str, Any] | None,
    where: str,
    ignore: Collection[str] = (),
    typed: bool = False,
) -> T:
    """Dataclass ``cls`` from the mapping ``raw`` (None: every default), rejecting unknown keys.

    Every settings dict of the package (environment, run settings, planner, model config, manifest entry)
    is read through here, so an unknown key is always the same one-line UsageError naming ``where.key``
    and the known keys, never silently dropped. Keys in ``ignore`` that ``cls`` does not declare are
    skipped (what another library adds, e.g. RLlib's own ``model_config`` keys); a missing required key or
    a value the dataclass refuses is a UsageError too. ``typed``: each value's type and bounds are checked
    first and the value put in its field's type (:func:`check_types`), for a file read from disk that
    nothing else has checked.
    """
    if raw is None:
        raw = {}
    if not isinstance(raw, Mapping):
        raise UsageError(f"{where}: expected a mapping, got {type(raw).__name__}")
    names = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    values = {str(k): v for k, v in raw.items() if k in names or k not in ignore}
    check_keys(cls, values, where)
    if typed:
        values = check_types(cls, values, where)
    try:
        return cls(**values)
    except TypeError as err:
        raise UsageError(f"{where}: {err}") from err
