"""Configuration: YAML files -> frozen dataclasses, validated at load, with a stable hash.

Values live in YAML only (``configs/default.yaml`` plus one overlay per operating condition);
this module owns the schema: each field's type, valid range and the source of its default
(paper / flappy / lit / calibrated / assumed). Any unknown key, missing key, wrong type or
out-of-range value raises :class:`~crl2rt.errors.ConfigError` naming the key, the value and
what is valid.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import types
import typing
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from crl2rt.errors import ConfigError

SOURCES = ("paper", "flappy", "lit", "calibrated", "assumed", "derived")


def param(
    *,
    lo: float | None = None,
    hi: float | None = None,
    lo_open: bool = False,
    choices: tuple[str, ...] | None = None,
    length: int | None = None,
    source: str = "assumed",
    unit: str = "",
) -> Any:
    """A schema field: bounds (``lo`` inclusive unless ``lo_open``; ``hi`` inclusive), source, unit."""
    assert source in SOURCES, source
    meta = {"lo": lo, "hi": hi, "lo_open": lo_open, "choices": choices, "length": length,
            "source": source, "unit": unit}
    return field(metadata=meta)


# ---------------------------------------------------------------------------------------------
# Plant


@dataclass(frozen=True)
class InertiaConfig:
    J_WYY: float = param(lo=0, lo_open=True, source="flappy", unit="kg m^2")
    J_WZZ: float = param(lo=0, lo_open=True, source="flappy", unit="kg m^2")
    J_WYZ: float = param(source="flappy", unit="kg m^2")
    J_MZZ: float = param(lo=0, lo_open=True, source="flappy", unit="kg m^2")


@dataclass(frozen=True)
class MotorConfig:
    const_motor: float = param(lo=0, lo_open=True, source="calibrated", unit="N m")


@dataclass(frozen=True)
class AeroConfig:
    rho: float = param(lo=0, lo_open=True, source="lit", unit="kg/m^3")
    wing_length: float = param(lo=0, lo_open=True, source="flappy", unit="m")
    mean_chord: float = param(lo=0, lo_open=True, source="flappy", unit="m")
    r22: float = param(lo=0, lo_open=True, source="flappy")
    r33: float = param(lo=0, lo_open=True, source="flappy")
    z_cp2: float = param(lo=0, source="flappy")
    z_rd: float = param(lo=0, source="flappy")
    cn_coeffs: tuple[float, ...] = param(length=3, source="flappy")
    dcp_coeffs: tuple[float, ...] = param(length=4, source="flappy")
    rot_damping_coeff: float = param(lo=0, source="flappy")


@dataclass(frozen=True)
class TandemConfig:
    mean_fore: float = param(lo=-0.9, hi=0.9, source="lit")
    mean_hind: float = param(lo=-0.9, hi=0.9, source="lit")
    unsteady_gain: float = param(lo=0, hi=0.5, source="assumed")
    phi_ref_deg: float = param(lo=1, hi=90, source="assumed", unit="deg")
    kappa_max: float = param(lo=0.1, hi=100, source="assumed")


@dataclass(frozen=True)
class MembraneConfig:
    theta_lim: float = param(lo=0.05, hi=1.5, source="flappy", unit="rad")
    k_m: float = param(lo=0, source="assumed", unit="N m/rad")
    c_m: float = param(lo=0, source="assumed", unit="N m s/rad")
    k_s: float = param(lo=0, source="assumed", unit="N m/rad")
    c_s: float = param(lo=0, source="assumed", unit="N m s/rad")
    smooth_width: float = param(lo=1e-4, hi=0.2, source="assumed", unit="rad")


@dataclass(frozen=True)
class YawConfig:
    bias_rad: float = param(lo=-0.5, hi=0.5, source="assumed", unit="rad")
    k_bias: float = param(lo=0, source="assumed", unit="N m/rad")
    contact_rad: float = param(lo=0.05, hi=1.5, source="assumed", unit="rad")
    k_contact: float = param(lo=0, source="assumed", unit="N m/rad")
    c_contact: float = param(lo=0, source="assumed", unit="N m s/rad")


@dataclass(frozen=True)
class PlantConfig:
    inertia: InertiaConfig
    motor: MotorConfig
    aero: AeroConfig
    tandem: TandemConfig
    membrane: MembraneConfig
    yaw: YawConfig

    def __post_init__(self) -> None:
        i = self.inertia
        det = i.J_MZZ * i.J_WYY + i.J_WYY * i.J_WZZ - i.J_WYZ**2
        if det <= 0:
            raise ConfigError("plant.inertia.J_WYZ", i.J_WYZ,
                              "the per-wing mass matrix must be positive definite (Eq. 11: C > 0)")


# ---------------------------------------------------------------------------------------------
# Task: condition, reference, cost, episode


@dataclass(frozen=True)
class ConditionConfig:
    name: str = param(source="paper")
    frequency_hz: float = param(lo=1, hi=200, source="paper", unit="Hz")
    yaw_mechanism: bool = param(source="paper")


@dataclass(frozen=True)
class ReferenceConfig:
    phases_deg: tuple[float, ...] = param(length=4, source="assumed", unit="deg")
    amplitude_nominal_deg: float = param(lo=1, hi=89, source="paper", unit="deg")
    amplitude_min_deg: float = param(lo=1, hi=89, source="paper", unit="deg")
    amplitude_max_deg: float = param(lo=1, hi=89, source="paper", unit="deg")
    amplitude_step_deg: float = param(lo=0.1, hi=30, source="paper", unit="deg")
    amplitude_sd_deg: float = param(lo=0.1, hi=90, source="paper", unit="deg")
    p_nominal: float = param(lo=0, hi=1, source="paper")
    amplitude_hold_s: float = param(lo=0.001, hi=1e6, source="assumed", unit="s")

    def __post_init__(self) -> None:
        if self.amplitude_min_deg > self.amplitude_max_deg:
            raise ConfigError("reference.amplitude_min_deg", self.amplitude_min_deg,
                              f"must be <= amplitude_max_deg ({self.amplitude_max_deg})")


@dataclass(frozen=True)
class TaskConfig:
    history: int = param(lo=0, hi=64, source="paper")
    horizon: int = param(lo=0, hi=64, source="paper")
    cost_scale: float = param(lo=0, lo_open=True, source="assumed")
    damage_deg: float = param(lo=1, hi=180, source="paper", unit="deg")
    angle_scale_rad: float = param(lo=0.01, hi=10, source="assumed", unit="rad")

    @property
    def state_dim(self) -> int:
        """Eq. 76: (M+1) observation/action pairs of 4+4 values and H+1 future commands of 4."""
        return 8 * (self.history + 1) + 4 * (self.horizon + 1)


@dataclass(frozen=True)
class SimConfig:
    dt: float = param(lo=1e-5, hi=0.01, source="paper", unit="s")
    integrator: str = param(choices=("fast", "radau"), source="assumed")
    substeps: int = param(lo=1, hi=64, source="derived")
    newton_tol: float = param(lo=1e-14, hi=1e-2, source="assumed")
    newton_max_iter: int = param(lo=2, hi=50, source="assumed")
    radau_rtol: float = param(lo=1e-13, hi=1e-1, source="assumed")
    radau_atol: float = param(lo=1e-15, hi=1e-1, source="assumed")


# ---------------------------------------------------------------------------------------------
# Classical controllers


@dataclass(frozen=True)
class PIDConfig:
    """PID gains (Table 2; error in rad, output a normalised action)."""

    kp: float = param(lo=0, source="paper")
    ki: float = param(lo=0, source="paper")
    kd: float = param(lo=0, source="paper")
    integral_limit: float = param(lo=0, lo_open=True, source="assumed", unit="rad s")


@dataclass(frozen=True)
class APIDConfig(PIDConfig):
    """PID gains (Table 3) plus the MIT-rule adaptation."""

    learning_rate: float = param(lo=0, hi=1, source="paper")
    gain_max_factor: float = param(lo=1, hi=1000, source="assumed")


@dataclass(frozen=True)
class MRACConfig(PIDConfig):
    """PID feedback gains (Table 4) plus the RLS plant model and reference model."""

    ar_order: int = param(lo=1, hi=6, source="assumed")
    forgetting: float = param(lo=0.9, hi=1.0, source="assumed")
    rls_init_cov: float = param(lo=1e-6, hi=1e12, source="assumed")
    model_pole: float = param(lo=0, hi=0.999, source="assumed")
    feedforward_gain: float = param(lo=0, hi=1, source="assumed")
    b_min: float = param(lo=0, lo_open=True, source="assumed")


@dataclass(frozen=True)
class ControllersConfig:
    pid: PIDConfig
    apid: APIDConfig
    mrac: MRACConfig


@dataclass(frozen=True)
class Config:
    """The effective configuration of one run."""

    plant: PlantConfig
    condition: ConditionConfig
    reference: ReferenceConfig
    task: TaskConfig
    sim: SimConfig
    controllers: ControllersConfig
    seed: int = param(lo=0, hi=2**63 - 1, source="assumed")

    def to_dict(self) -> dict[str, Any]:
        """Plain nested dict (tuples become lists), as YAML or JSON would hold it."""
        return json.loads(json.dumps(dataclasses.asdict(self)))

    def hash(self) -> str:
        """Stable 16-hex-digit hash of the effective config (used in the handshake)."""
        blob = json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(blob.encode()).hexdigest()[:16]

    def replace(self, **overrides: Any) -> Config:
        """A copy with dotted-key overrides applied and validated, e.g. ``{"sim.integrator": "radau"}``."""
        data = self.to_dict()
        _apply_overrides(data, overrides)
        return build(Config, data)


# ---------------------------------------------------------------------------------------------
# Loading and validation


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
    _apply_overrides(data, overrides or {})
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


def _apply_overrides(data: dict[str, Any], overrides: dict[str, Any]) -> None:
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
        if not isinstance(value, list | tuple):
            raise ConfigError(key, value, "expected a list of numbers")
        items = tuple(_check_scalar(f"{key}[{i}]", v, float, meta) for i, v in enumerate(value))
        if meta.get("length") is not None and len(items) != meta["length"]:
            raise ConfigError(key, value, f"expected exactly {meta['length']} numbers")
        return items
    if isinstance(hint, types.UnionType):
        raise TypeError(f"unsupported schema type for {key}: {hint}")
    return _check_scalar(key, value, hint, meta)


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
