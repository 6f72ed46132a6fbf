"""Strict loading of frozen dataclass configs from plain dicts (YAML, JSON, MLflow params).

Unknown keys are errors naming the dotted path and the allowed keys; values are checked against the
annotated types, so a typo never silently falls back to a default.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import hashlib
import json
import math
import types
import typing
from collections.abc import Mapping
from typing import Any, TypeVar

from urbanexp.platform.errors import ConfigError

T = TypeVar("T")


def from_dict(cls: type[T], data: Mapping[str, Any] | None, where: str = "") -> T:
    """Build the frozen dataclass ``cls`` from ``data``, validating keys and value types."""
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        raise ConfigError(
            f"{where or cls.__name__}: expected a mapping of keys, got {type(data).__name__} {quoted(data)}"
        )
    hints = _type_hints(cls)
    allowed = {f.name: f for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(data) - set(allowed))
    if unknown:
        raise ConfigError(
            f"unknown config key '{_join(where, unknown[0])}'; allowed keys at '{where or '<top>'}': "
            f"{', '.join(sorted(allowed))}"
        )
    values = {name: _coerce(hints[name], value, _join(where, name)) for name, value in data.items()}
    try:
        obj = cls(**values)
    except TypeError as exc:  # a required field is missing
        raise ConfigError(f"{where or cls.__name__}: {exc}") from None
    validate = getattr(obj, "validate", None)
    if validate is not None:
        validate(where)
    return obj


@functools.cache
def _type_hints(cls: type) -> dict[str, Any]:
    """The resolved annotations of a config class (resolving them is slow; a suite resolves thousands)."""
    return typing.get_type_hints(cls)


def to_dict(obj: Any) -> Any:
    """Plain-data view of a (nested) config: dataclasses become dicts, tuples become lists."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_dict(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, (list, tuple)):
        return [to_dict(v) for v in obj]
    if isinstance(obj, Mapping):
        return {str(k): to_dict(v) for k, v in obj.items()}
    return obj


def deep_merge(base: Mapping[str, Any], override: Mapping[str, Any]) -> dict[str, Any]:
    """A copy of ``base`` with ``override`` laid over it, mapping by mapping (a later value replaces a leaf)."""
    out = copy.deepcopy(dict(base))
    for key, value in override.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = deep_merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def stable_id(data: Any, length: int = 12) -> str:
    """A short hash of plain data that is the same on every machine and run."""
    text = json.dumps(to_dict(data), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:length]


def flatten(data: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Dotted-key view of nested plain data, for MLflow params."""
    out: dict[str, Any] = {}
    for key, value in data.items():
        path = _join(prefix, str(key))
        if isinstance(value, Mapping) and value:
            out.update(flatten(value, path))
        else:
            out[path] = value
    return out


QUOTE_LIMIT = 120  # [characters] of a value an error message quotes


def quoted(value: Any, limit: int = QUOTE_LIMIT) -> str:
    """``repr(value)`` cut to ``limit`` characters, built without formatting the whole value (a YAML alias bomb
    is small as a graph of shared objects and huge once written out)."""
    import reprlib

    short_repr = reprlib.Repr()
    short_repr.maxlevel, short_repr.maxlist, short_repr.maxdict, short_repr.maxtuple = 3, 6, 6, 6
    short_repr.maxstring = short_repr.maxother = limit
    short = short_repr.repr(value)
    return short if len(short) <= limit else short[: limit - 3] + "..."


def require(condition: bool, where: str, message: str) -> None:
    """Raise a ConfigError for ``where`` unless ``condition`` holds (validation, never ``assert``)."""
    if not condition:
        raise ConfigError(f"{where}: {message}")


def _join(prefix: str, key: str) -> str:
    return f"{prefix}.{key}" if prefix else key


def _coerce(tp: Any, value: Any, where: str) -> Any:
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if tp is Any:
        return value
    if origin in (typing.Union, types.UnionType):
        return _coerce_union(args, value, where)
    if origin is typing.Literal:
        if value not in args:
            raise ConfigError(f"{where}: got {quoted(value)}; allowed values: {', '.join(map(repr, args))}")
        return value
    if dataclasses.is_dataclass(tp):
        if value is None:  # `weather: null` must not quietly mean the defaults
            raise ConfigError(f"{where}: expected a mapping of keys, got null; leave it out for the defaults")
        return from_dict(tp, value, where)
    if origin is tuple:
        return _coerce_tuple(args, value, where)
    if origin in (dict, Mapping) or tp is dict:
        if not isinstance(value, Mapping):
            raise ConfigError(f"{where}: expected a mapping, got {quoted(value)}")
        return dict(value)
    return _coerce_scalar(tp, value, where)


def _coerce_union(args: tuple, value: Any, where: str) -> Any:
    if value is None and type(None) in args:
        return None
    errors = []
    for arg in (a for a in args if a is not type(None)):
        try:
            return _coerce(arg, value, where)
        except ConfigError as exc:
            errors.append(str(exc))
    raise ConfigError(errors[0])


def _coerce_tuple(args: tuple, value: Any, where: str) -> tuple:
    if not isinstance(value, (list, tuple)):
        raise ConfigError(f"{where}: expected a list, got {quoted(value)}")
    if len(args) == 2 and args[1] is Ellipsis:
        return tuple(_coerce(args[0], v, f"{where}[{i}]") for i, v in enumerate(value))
    if len(args) != len(value):
        raise ConfigError(f"{where}: expected a list of {len(args)} values, got {quoted(value)}")
    return tuple(_coerce(a, v, f"{where}[{i}]") for i, (a, v) in enumerate(zip(args, value, strict=True)))


_SCALARS = {bool: "true or false", int: "an integer", float: "a number", str: "a string"}


def _coerce_scalar(tp: Any, value: Any, where: str) -> Any:
    if tp not in _SCALARS:
        return value
    ok = {
        bool: isinstance(value, bool),
        int: isinstance(value, int) and not isinstance(value, bool),
        float: isinstance(value, (int, float)) and not isinstance(value, bool),
        str: isinstance(value, str),
    }[tp]
    if not ok:
        raise ConfigError(f"{where}: expected {_SCALARS[tp]}, got {quoted(value)}")
    if tp is float and not math.isfinite(value):  # YAML's .inf and .nan: no budget, rate or time is infinite
        raise ConfigError(f"{where}: expected a finite number, got {quoted(value)}")
    return float(value) if tp is float else value
