"""The configuration schema: one frozen dataclass per section, each field's range, unit, source.

Values live in YAML only (``configs/default.yaml`` plus one overlay per operating condition);
this module says what each value means and what is valid (``param``); ``loader`` reads the
YAML and ``validate`` checks it against this. Sources: paper / flappy / lit / calibrated /
assumed / derived.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass, field
from typing import Any

from crl2rt.config.validate import apply_overrides, build
from crl2rt.errors import ConfigError
from crl2rt.paper import CONTROLLERS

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
class PaperMRACConfig(MRACConfig):
    """``mrac-paper``: the MRAC of ``mrac`` with a weaker model-inverse feedforward, calibrated
    on MRAC alone to land within x1.5 of the paper's Table 11 MRAC column (docs/learning.md)."""

    feedforward_gain: float = param(lo=0, hi=1, source="calibrated")


@dataclass(frozen=True)
class ControllersConfig:
    """One section per name of ``paper.CONTROLLERS``, under ``paper.config_key(name)``."""

    pid: PIDConfig
    apid: APIDConfig
    mrac: MRACConfig
    mrac_paper: PaperMRACConfig


# ---------------------------------------------------------------------------------------------
# Networks and the edge

ACTIVATION_CHOICES = ("tanh", "relu", "linear")


@dataclass(frozen=True)
class NetworkConfig:
    """Layer widths of the actor (edge and cloud) and the critic (cloud only)."""

    actor_hidden: tuple[int, ...] = param(lo=1, hi=4096, source="assumed")
    actor_activation: str = param(choices=ACTIVATION_CHOICES, source="assumed")
    actor_output: str = param(choices=ACTIVATION_CHOICES, source="assumed")
    critic_hidden: tuple[int, ...] = param(lo=1, hi=4096, source="assumed")
    critic_activation: str = param(choices=ACTIVATION_CHOICES, source="assumed")

    def actor_shape(self, state_dim: int, action_dim: int = 4) -> tuple[tuple[int, int, str], ...]:
        """((in, out, activation), ...) per layer: what the edge accepts in a weight blob."""
        widths = (state_dim, *self.actor_hidden, action_dim)
        acts = (self.actor_activation,) * len(self.actor_hidden) + (self.actor_output,)
        return tuple((widths[i], widths[i + 1], acts[i]) for i in range(len(acts)))


@dataclass(frozen=True)
class EdgeConfig:
    """The time-interleaved edge (Alg. 1, Eq. 55)."""

    controller: str = param(choices=CONTROLLERS, source="paper")
    classical_steps: int = param(lo=1, hi=1000, source="paper")
    actor_steps: int = param(lo=0, hi=1000, source="paper")
    ticp: float = param(lo=0, hi=1, source="calibrated")
    ticp_mode: str = param(choices=("additive", "relative"), source="calibrated")
    actor_mode: str = param(choices=("direct", "residual", "gain"), source="calibrated")
    shield_deg: float = param(lo=0, hi=180, source="assumed", unit="deg")
    gc_freeze: bool = param(source="assumed")
    # the performance guard (edge/guard.py): relative tracking error over windows of this many
    # steps under the actor against the classical controller's (0 = off); each window starts
    # settle steps after a switch; a trip when worse by the margins; the actor then held off
    guard_window_steps: int = param(lo=0, hi=1_000_000, source="calibrated", unit="steps")
    guard_settle_steps: int = param(lo=0, hi=1_000_000, source="calibrated", unit="steps")
    guard_margin: float = param(lo=0, hi=100, source="calibrated")
    guard_margin_abs: float = param(lo=0, hi=100, source="calibrated")
    guard_hold_steps: int = param(lo=1, hi=10**9, source="assumed", unit="steps")
    # its no-regression tier: a trip when the cost of the last regress_window steps under the
    # actor (n while fewer) exceeds the classical controller's at the same amplitudes by the
    # factor 1 + margin sqrt(window / n); 0 = off
    guard_regress_window_steps: int = param(lo=0, hi=1_000_000, source="assumed", unit="steps")
    guard_regress_margin: float = param(lo=0, hi=100, source="assumed")
    # its learning allowance: the first this many steps under the actor in a run are judged with
    # a margin of 50 % (edge/guard.py: ALLOW_MARGIN)
    guard_allow_steps: int = param(lo=0, hi=10**9, source="assumed", unit="steps")
    # audits: after this many actor steps in a row, the classical controller alone measured again
    guard_audit_every_steps: int = param(lo=0, hi=10**9, source="assumed", unit="steps")
    guard_audit_steps: int = param(lo=0, hi=1_000_000, source="assumed", unit="steps")

    def __post_init__(self) -> None:
        if self.guard_audit_every_steps and self.guard_audit_steps < self.guard_window_steps:
            raise ConfigError("edge.guard_audit_steps", self.guard_audit_steps,
                              f"must be >= guard_window_steps ({self.guard_window_steps}): an "
                              "audit replaces the baseline, which needs a window of steps")
        clean = 2 * self.guard_regress_window_steps
        if self.guard_audit_every_steps and self.guard_audit_every_steps < clean:
            raise ConfigError("edge.guard_audit_every_steps", self.guard_audit_every_steps,
                              f"must be 0 or >= 2 guard_regress_window_steps ({clean}): the "
                              "guard's back-off ends only after that many actor steps in a row")


# ---------------------------------------------------------------------------------------------
# The cloud: learner, composer, and its update and publish cadence (roles/cloud.py)


@dataclass(frozen=True)
class LearnerConfig:
    """Deterministic actor-critic with a SARSA critic and Lion (Section VI-B)."""

    gamma: float = param(lo=0, hi=0.999, source="paper")
    actor_lr: float = param(lo=0, lo_open=True, hi=1, source="calibrated")
    critic_lr: float = param(lo=0, lo_open=True, hi=1, source="calibrated")
    lion_betas: tuple[float, ...] = param(lo=0, hi=0.9999, length=2, source="lit")
    weight_decay: float = param(lo=0, hi=10, source="assumed")
    replay_size: int = param(lo=16, hi=10_000_000, source="paper")
    critic_batch: int = param(lo=1, hi=65536, source="paper")
    actor_batch: int = param(lo=1, hi=65536, source="paper")
    start_step: int = param(lo=1, hi=10_000_000, source="paper")
    init_gain: float = param(lo=0, lo_open=True, hi=10, source="paper")
    output_init_scale: float = param(lo=0, hi=10, source="calibrated")
    device: str = param(choices=("auto", "cpu", "cuda"), source="assumed")
    torch_threads: int = param(lo=1, hi=256, source="assumed")


@dataclass(frozen=True)
class ComposerConfig:
    """Rule-based policy composer (Alg. 2): segments of L steps, phases of up to N segments."""

    enabled: bool = param(source="paper")
    segment_steps: int = param(lo=2, hi=10_000_000, source="assumed")
    max_segments: int = param(lo=1, hi=100_000, source="assumed")
    beta: float = param(lo=0, hi=1, source="assumed")
    noise_partial: float = param(lo=0, hi=10, source="paper")
    noise_slow: float = param(lo=0, hi=10, source="paper")
    noise_explore: float = param(lo=0, hi=10, source="paper")
    noise_scale: float = param(lo=0, hi=10, source="calibrated")  # factor on the three above
    # cut a segment short, back to the best weights, when its running Q-bar exceeds the best
    # by more than this fraction (0 = never; not in the paper), checked every check_fraction L
    abort_margin: float = param(lo=0, hi=100, source="calibrated")
    abort_check_fraction: float = param(lo=0.01, hi=1, source="assumed")
    # the margin holds for a mean over this fraction of L; over n steps it is
    # margin * sqrt(fraction * L / n), the way a mean's noise shrinks (0 = the same at every n)
    abort_margin_fraction: float = param(lo=0, hi=1, source="calibrated")
    # the weights an improving segment leaves as the best: its end weights (the paper: all its
    # updates) or the mean of the weights the edge ran over it, row-weighted (what its Q-bar measured)
    best_weights: str = param(choices=("end", "mean"), source="calibrated")
    # segments judged on cost / level^p (level: the reference's own cost, lambda sum |r_k|):
    # p = 1 (linear) or fitted online from blocks of one amplitude hold (fit; cloud/difficulty.py)
    level_rule: str = param(choices=("linear", "fit"), source="calibrated")
    level_fit_blocks: int = param(lo=2, hi=10_000, source="assumed")  # holds per group of the fit


@dataclass(frozen=True)
class RunnerConfig:
    """The cloud core's cadence, in every driver: updates owed per row, updates per publication."""

    updates_per_step: float = param(lo=0, hi=64, source="assumed")
    publish_every: int = param(lo=1, hi=10_000_000, source="assumed")


@dataclass(frozen=True)
class Config:
    """The effective configuration of one run."""

    plant: PlantConfig
    condition: ConditionConfig
    reference: ReferenceConfig
    task: TaskConfig
    sim: SimConfig
    controllers: ControllersConfig
    network: NetworkConfig
    edge: EdgeConfig
    learner: LearnerConfig
    composer: ComposerConfig
    runner: RunnerConfig
    seed: int = param(lo=0, hi=2**63 - 1, source="assumed")

    def to_dict(self) -> dict[str, Any]:
        """Plain nested dict (tuples become lists), as YAML or JSON would hold it."""
        return json.loads(json.dumps(dataclasses.asdict(self)))

    def hash(self, without: tuple[str, ...] = ()) -> str:
        """Stable 16-hex-digit hash of the effective config (used in the handshake), optionally
        of all but the sections named in ``without``."""
        data = {k: v for k, v in self.to_dict().items() if k not in without}
        blob = json.dumps(data, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(blob.encode()).hexdigest()[:16]

    def for_controller(self, name: str) -> Config:
        """This config with ``edge.controller`` = ``name``: the classical controller in the loop
        (in the config hash, so a cloud learning for another controller is refused)."""
        return self if self.edge.controller == name else self.replace(**{"edge.controller": name})

    def replace(self, **overrides: Any) -> Config:
        """A copy with dotted-key overrides applied and validated, e.g. ``{"sim.integrator": "radau"}``."""
        data = self.to_dict()
        apply_overrides(data, overrides)
        return build(Config, data)
