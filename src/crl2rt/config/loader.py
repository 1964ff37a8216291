"""Loading the YAML configuration: the shipped defaults, a condition overlay, dotted overrides.

Reading and merging live here; checking each value is ``validate.build``'s (shared with
``Config.replace``). A file that cannot be read or parsed raises
:class:`~crl2rt.errors.ConfigError` naming the file, and for a syntax error its line and column.
"""

from __future__ import annotations

import dataclasses
import typing
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from crl2rt.config.schema import Config
from crl2rt.config.validate import apply_overrides, build
from crl2rt.errors import ConfigError

__all__ = ["apply_overrides", "build", "condition_names", "load_config", "schema_rows"]


def _config_dir() -> Path:
    return Path(str(resources.files("crl2rt") / "configs"))


def condition_names() -> list[str]:
    """Names of the operating conditions shipped in ``configs/conditions``."""
    return sorted(p.stem for p in (_config_dir() / "conditions").glob("*.yaml"))


def load_config(
    path: str | Path | None = None,
    *,
    condition: str | None = None,
    overrides: dict[str, Any] | None = None,
) -> Config:
    """The effective config: ``default.yaml`` (or the file at ``path``), then the condition's
    overlay, then ``overrides`` (dotted keys, e.g. ``{"sim.integrator": "radau"}``), validated.

    ``condition`` and ``overrides`` are keyword-only: ``load_config(condition="load2-40hz")``.
    """
    data = _read_yaml(_config_path(path) if path else _config_dir() / "default.yaml")
    if condition is not None:
        names = condition_names()
        if condition not in names:
            raise ConfigError("condition", condition, f"valid conditions are {names}")
        _deep_merge(data, _read_yaml(_config_dir() / "conditions" / f"{condition}.yaml"))
    apply_overrides(data, overrides or {})
    return build(Config, data)


def _config_path(path: str | Path) -> Path:
    """``path`` as a file; a condition's name given as a path is refused with the right call."""
    file = Path(path)
    if not file.exists() and str(path) in condition_names():
        raise ConfigError("path", str(path), f"no such config file; did you mean condition={str(path)!r}?")
    return file


def _read_yaml(path: Path) -> dict[str, Any]:
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError("<file>", str(path), f"cannot be read ({exc.strerror})") from exc
    try:
        data = yaml.safe_load(text)
    except yaml.MarkedYAMLError as exc:
        raise ConfigError("<file>", str(path), f"is not valid YAML: {_where(exc)}") from exc
    except yaml.YAMLError as exc:
        raise ConfigError("<file>", str(path), f"is not valid YAML: {exc}") from exc
    if not isinstance(data, dict):
        raise ConfigError("<file>", str(path), "must hold a YAML mapping at top level")
    return data


def _where(exc: yaml.MarkedYAMLError) -> str:
    """'line L, column C: problem (context)', 1-based, from PyYAML's marks (not its text)."""
    mark = exc.problem_mark or exc.context_mark
    at = f"line {mark.line + 1}, column {mark.column + 1}: " if mark is not None else ""
    context = f" ({exc.context})" if exc.context else ""
    return f"{at}{exc.problem or 'syntax error'}{context}"


def _deep_merge(base: dict[str, Any], extra: dict[str, Any]) -> None:
    for key, value in extra.items():
        if isinstance(value, dict) and isinstance(base.get(key), dict):
            _deep_merge(base[key], value)
        else:
            base[key] = value


def schema_rows(cls: type = Config, path: str = "") -> list[tuple[str, str, str]]:
    """(dotted key, unit, source) for every leaf of the schema, for docs and audits."""
    rows = []
    hints = typing.get_type_hints(cls)
    for fld in dataclasses.fields(cls):
        hint = hints[fld.name]
        key = f"{path}.{fld.name}" if path else fld.name
        if dataclasses.is_dataclass(hint):
            rows.extend(schema_rows(hint, key))
        else:
            rows.append((key, fld.metadata.get("unit", ""), fld.metadata.get("source", "")))
    return rows
