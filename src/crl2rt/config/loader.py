"""Loading the YAML configuration and checking it against the schema, with clear errors.

Any unknown key, missing key, wrong type or out-of-range value raises
:class:`~crl2rt.errors.ConfigError` naming the key, the value and what is valid.
"""

from __future__ import annotations

import dataclasses
import math
import re
import types
import typing
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from crl2rt.config.schema import Config
from crl2rt.errors import ConfigError


def _config_dir() -> Path:
    return Path(str(resources.files("crl2rt") / "configs"))


def condition_names() -> list[str]:
    """Names of the operating conditions shipped in ``configs/conditions``."""
    return sorted(p.stem for p in (_config_dir() / "conditions").glob("*.yaml"))


def load_config(
    path: str | Path | None = None,
    condition: str | None = None,
    overrides: dict[str, Any] | None = None,
) -> Config:
    """Load ``default.yaml`` (or ``path``), overlay a condition file and dotted overrides, validate."""
    data = _read_yaml(Path(path) if path else _config_dir() / "default.yaml")
    if condition is not None:
        names = condition_names()
        if condition not in names:
            raise ConfigError("condition", condition, f"valid conditions are {names}")
        _deep_merge(data, _read_yaml(_config_dir() / "conditions" / f"{condition}.yaml"))
    apply_overrides(data, overrides or {})
    return build(Config, data)


def _read_yaml(path: Path) -> dict[str, Any]:
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError("<file>", str(path), f"cannot be read ({exc.strerror})") from exc
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError("<file>", str(path), f"is not valid YAML: {exc}") from exc
    if not isinstance(data, dict):
        raise ConfigError("<file>", str(path), "must hold a YAML mapping at top level")
    return data


def _deep_merge(base: dict[str, Any], extra: dict[str, Any]) -> None:
    for key, value in extra.items():
        if isinstance(value, dict) and isinstance(base.get(key), dict):
            _deep_merge(base[key], value)
        else:
            base[key] = value


def apply_overrides(data: dict[str, Any], overrides: dict[str, Any]) -> None:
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


def schema_rows(cls: type = Config, path: str = "") -> list[tuple[str, str, str]]:
    """(dotted key, unit, source) for every leaf of the schema, for docs and audits."""
    rows = []
    hints = typing.get_type_hints(cls)
    for fld in dataclasses.fields(cls):
        hint = hints[fld.name]
        key = _join(path, fld.name)
        if dataclasses.is_dataclass(hint):
            rows.extend(schema_rows(hint, key))
        else:
            rows.append((key, fld.metadata.get("unit", ""), fld.metadata.get("source", "")))
    return rows
