"""Building the frozen config dataclasses from nested dicts, checking every key and value.

Generic over any dataclass whose fields carry ``schema.param`` metadata, so that both the
loader and ``Config.replace`` use it without importing each other. Every unknown key, missing
key, wrong type or out-of-range value raises :class:`~crl2rt.errors.ConfigError` naming the
key, the value and what is valid.
"""

from __future__ import annotations

import dataclasses
import math
import re
import types
import typing
from typing import Any

from crl2rt.errors import ConfigError


def apply_overrides(data: dict[str, Any], overrides: dict[str, Any]) -> None:
    """Set each dotted key of ``overrides`` in nested ``data``; the sections must exist."""
    for dotted, value in overrides.items():
        node = data
        *parents, leaf = dotted.split(".")
        for i, part in enumerate(parents):
            child = node.get(part)
            if not isinstance(child, dict):
                where = ".".join(parents[: i + 1])
                raise ConfigError(dotted, value, f"'{where}' is not a section of the config")
            node = child
        node[leaf] = value


def build(cls: type, data: Any, path: str = "") -> Any:
    """Construct dataclass ``cls`` from nested ``data``, checking every key and value."""
    if not isinstance(data, dict):
        raise ConfigError(path or "<root>", data, f"expected a mapping for section {cls.__name__}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    for key in data:
        if key not in fields:
            raise ConfigError(_join(path, str(key)), data[key],
                              f"unknown key; valid keys here are {sorted(fields)}")
    values = {}
    for name, fld in fields.items():
        key = _join(path, name)
        hint = hints[name]
        if dataclasses.is_dataclass(hint):
            values[name] = build(hint, data.get(name, {}), key)
            continue
        if name not in data:
            raise ConfigError(key, None, "is missing; every parameter must be given in the config")
        values[name] = _check_value(key, data[name], hint, fld.metadata)
    return cls(**values)


def _join(path: str, name: str) -> str:
    return f"{path}.{name}" if path else name


def _check_value(key: str, value: Any, hint: Any, meta: Any) -> Any:
    origin = typing.get_origin(hint)
    if origin is tuple:
        kind = typing.get_args(hint)[0]
        noun = "integers" if kind is int else "numbers"
        if not isinstance(value, list | tuple):
            raise ConfigError(key, value, f"expected a list of {noun}")
        items = tuple(_check_scalar(f"{key}[{i}]", v, kind, meta) for i, v in enumerate(value))
        if meta.get("length") is not None and len(items) != meta["length"]:
            raise ConfigError(key, value, f"expected exactly {meta['length']} {noun}")
        return items
    if isinstance(hint, types.UnionType):
        raise TypeError(f"unsupported schema type for {key}: {hint}")
    return _check_scalar(key, value, hint, meta)


_EXPONENT_ONLY = re.compile(r"[-+]?[0-9]+[eE][-+]?[0-9]+")


def _check_scalar(key: str, value: Any, kind: type, meta: Any) -> Any:
    if kind is bool:
        if not isinstance(value, bool):
            raise ConfigError(key, value, "expected true or false")
        return value
    if kind is str:
        if not isinstance(value, str):
            raise ConfigError(key, value, "expected a string")
        if meta.get("choices") and value not in meta["choices"]:
            raise ConfigError(key, value, f"valid values are {list(meta['choices'])}")
        return value
    if kind is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(key, value, "expected an integer")
    elif kind is float:
        if isinstance(value, str) and _EXPONENT_ONLY.fullmatch(value):
            value = float(value)  # YAML 1.1 reads 6e-6 (no dot) as a string; it is a number
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(key, value, "expected a number")
        value = float(value)
        if not math.isfinite(value):
            raise ConfigError(key, value, "expected a finite number")
    lo, hi = meta.get("lo"), meta.get("hi")
    if lo is not None and (value < lo or (meta.get("lo_open") and value == lo)):
        bound = f"> {lo}" if meta.get("lo_open") else f">= {lo}"
        raise ConfigError(key, value, f"must be {bound}" + (f" and <= {hi}" if hi is not None else ""))
    if hi is not None and value > hi:
        raise ConfigError(key, value, f"must be <= {hi}" + (f" and >= {lo}" if lo is not None else ""))
    return value
