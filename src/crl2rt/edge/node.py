"""The edge node: one sans-IO step function interleaving a classical controller with the actor.

Per sensor reading (step k, flap angles, now), ``EdgeNode.step`` runs the CPG (Eq. 1), the
state (Eq. 76), the cost (Eq. 17), then either the classical controller or the NumPy actor by
the time-interleaved schedule (Alg. 1: within each cycle of ``classical_steps +
actor_steps`` steps, the first are classical; the paper's 1:1 gives even k classical, odd k
actor). Safety: every action is clamped to [-1, 1]; an actor output that is not finite is
replaced by the classical action for that step and counted (``fallbacks``), and so is the
actor's turn while some wing's tracking error exceeds ``edge.shield_deg`` (``shielded``).
In the classical slots, once weights are in force, the classical action is perturbed by u,
drawn per wing uniformly in [-ε, ε] (ε_TICP, Eq. 55): a (1 + u) (``edge.ticp_mode:
relative``) or a + u (``additive``). In the actor slots the actor's output
is the action (``edge.actor_mode: direct``, Eq. 39), or is added to the controller's own
action for that step (``residual``) or scales it (``gain``); the transition row then carries
the action in the actor's terms (the deviation from the controller's action, or the gain).
New weights are validated by ``offer_weights`` off the per-step path and installed by one
reference swap in the next classical slot (Eq. 37); the previous version is kept for
``rollback``; a version outside 1..MAX_VERSION, or not newer than any offered before, is
refused. Over the wire the plant reports the action it applied over each step; where it
held an older one (a missed deadline), ``take_applied`` puts that one into the state history and
the controller's model and gives the last row's action amended to it. The performance guard
(edge/guard.py) sees every step's cost and holds the actor off, classical-only, when the
weights do worse than the classical controller alone (``guard_trips``, ``report()``); on a
trip the controller gets back what it had adapted (``Controller.adapted``) when they began.
A sensor angle that is not finite or beyond ``MAX_ANGLE_RAD`` is replaced by the last good one.

Nothing here reads a clock or touches a socket: ``now`` comes in, stage durations are taken
with the ``timer`` the entry point passes (``time.perf_counter_ns``) or not at all. After
``__init__`` and ``reset`` the step allocates nothing (tests/edge/test_node.py checks it).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numba
import numpy as np

from crl2rt.config import Config
from crl2rt.control.actor import ActorWeights, NumpyActor, decode_blob
from crl2rt.control.controllers import Controller, make_controller
from crl2rt.control.cost import damage_limit_rad, is_damage
from crl2rt.control.cpg import CPG
from crl2rt.control.state import StateBuilder
from crl2rt.edge.applied import AS_CHOSEN, INVALID, MAX_AMEND_GAP, amend_applied
from crl2rt.edge.guard import AUDIT, PROBE, TRIP, Guard
from crl2rt.edge.telemetry import StageTelemetry
from crl2rt.errors import ConfigError, WeightBlobError
from crl2rt.protocol import rows as tr
from crl2rt.protocol.messages import MAX_VERSION

TICP_BLOCK = 4096  # perturbation offsets drawn per refill
MAX_SKIP = 2000  # readings lost in a row beyond which the node restarts the life (1 s at 2 kHz)
MAX_ANGLE_RAD = 4 * math.pi  # a flap angle beyond two turns is no reading (damage is at 90° off)


ACTOR_MODES = ("direct", "residual", "gain")  # edge.actor_mode, numbered for the kernel


@numba.njit(cache=True)
def _apply_actor(action: np.ndarray, base: np.ndarray, mode: int) -> bool:
    """The actor's output mu (in ``action``) made the applied action, in place and clamped to
    [-1, 1]: mu (direct), base + mu (residual) or base (1 + mu) (gain). False, and the action
    untouched, if any value of mu is not finite."""
    for i in range(action.shape[0]):
        if not math.isfinite(action[i]):
            return False
    for i in range(action.shape[0]):
        a = action[i] if mode == 0 else base[i] + action[i] if mode == 1 else base[i] * (1.0 + action[i])
        action[i] = min(1.0, max(-1.0, a))
    return True


@numba.njit(cache=True)
def _copy_finite(src: np.ndarray, dst: np.ndarray) -> int:
    """dst[i] = src[i] where finite and within ±MAX_ANGLE_RAD; the number of values that were not."""
    bad = 0
    for i in range(dst.shape[0]):
        if math.isfinite(src[i]) and abs(src[i]) <= MAX_ANGLE_RAD:
            dst[i] = src[i]
        else:
            bad += 1
    return bad


@numba.njit(cache=True)
def _cost_and_level(ref: np.ndarray, phi: np.ndarray, scale: float) -> tuple[float, float]:
    """c_k = λ Σ|r_k,i − φ_k,i| (Eq. 17, as control/cost.py's tracking_cost) and the guard's
    level ℓ_k = λ Σ|r_k,i| (the cost of not moving), in one call."""
    total = 0.0
    level = 0.0
    for i in range(4):
        total += abs(ref[i] - phi[i])
        level += abs(ref[i])
    return scale * total, scale * level


@numba.njit(cache=True)
def _perturb_clamp(action: np.ndarray, offsets: np.ndarray, relative: bool) -> None:
    for i in range(action.shape[0]):
        u = offsets[i] * action[i] if relative else offsets[i]
        action[i] = min(1.0, max(-1.0, action[i] + u))


@dataclass
class EdgeCounters:
    """What the node has done since start-up (reported in telemetry and the final line)."""

    steps: int = 0
    classical: int = 0
    actor: int = 0
    fallbacks: int = 0
    shielded: int = 0
    bad_sensor: int = 0
    skipped_steps: int = 0
    stale_steps: int = 0
    resyncs: int = 0
    damage: int = 0
    installs: int = 0
    rollbacks: int = 0
    rejected_blobs: int = 0
    unapplied: int = 0  # steps whose action the plant did not apply (it held an older one)
    bad_applied: int = 0  # applied actions reported that were no valid action (ignored)
    guard_trips: int = 0  # weights the performance guard found worse than classical (both tiers)
    guard_regressions: int = 0  # of those, trips of the no-regression tier
    guard_probes: int = 0  # actor held off to measure the classical baseline first
    guard_audits: int = 0  # actor held off to measure the classical baseline again


class EdgeNode:
    """The per-step edge computation; one instance per control loop."""

    def __init__(self, cfg: Config, *, controller: str | Controller | None = None,
                 classical_only: bool = False, seed: int | None = None,
                 timer: Callable[[], int] | None = None, actor: NumpyActor | None = None) -> None:
        self.cfg = cfg
        e = cfg.edge
        self.controller = (controller if isinstance(controller, Controller)
                           else make_controller(controller or e.controller, cfg.controllers))
        self.cycle = e.classical_steps + e.actor_steps
        self.classical_steps = e.classical_steps
        self.forced_classical = classical_only or e.actor_steps == 0
        self.ticp = e.ticp
        self.ticp_relative = e.ticp_mode == "relative"
        self._mode = ACTOR_MODES.index(e.actor_mode)  # 0 direct, 1 residual, 2 gain
        self._gain = e.actor_mode == "gain"  # the row's action is u, written where u is chosen
        if e.actor_mode == "gain" and e.ticp_mode != "relative":
            raise ConfigError("edge.ticp_mode", e.ticp_mode,
                              "edge.actor_mode gain explores in the gain: use relative")
        self.dt = cfg.sim.dt
        self.cost_scale = cfg.task.cost_scale
        self.damage_limit = damage_limit_rad(cfg.task.damage_deg)
        self.shield_rad = math.radians(e.shield_deg)
        self.shape = cfg.network.actor_shape(cfg.task.state_dim)
        self.layout = tr.TransitionLayout(cfg.task.state_dim)
        self.cpg = CPG(cfg, seed=seed)
        self.states = StateBuilder(cfg.task)
        self.actor = actor or NumpyActor(self.shape)  # anything with infer(weights, state, out)
        self.telemetry = StageTelemetry()
        self.counters = EdgeCounters()
        self._timer = timer
        self._stage = {name: self.telemetry.index[name] for name in
                       ("cpg", "state", "cost", "classical", "actor", "weight_install")}
        self.transition = np.zeros(self.layout.width)
        self.state = self.transition[self.layout.state]  # s_k, a view into the row
        self.action = np.zeros(tr.N_ACTIONS)
        # rows: the last action chosen, the classical controller's own action this step
        # (base), and take_applied's amended action for the row of ``amended_step``
        self._held = np.zeros((3, tr.N_ACTIONS))
        self._last_action, self._base, self.amended_action = self._held
        self.amended_step = -1
        self._row_action = self.transition[self.layout.action]
        self._phi = np.zeros(tr.N_ACTIONS)
        self._rng = np.random.default_rng(cfg.seed if seed is None else seed)
        self._offsets = np.zeros((TICP_BLOCK, tr.N_ACTIONS))
        self._offset_index = TICP_BLOCK
        self.active: ActorWeights | None = None
        self.version = 0
        self.previous: tuple[ActorWeights, int] | None = None
        self.pending: tuple[ActorWeights, int] | None = None
        self.newest_offered = 0  # versions up to this one are refused (rolled back ones too)
        self.guard = self._make_guard()
        # the controller's adapted state as it was when the actor last began to act
        self._adapted = tuple(a.copy() for a in self.controller.adapted)
        self._alone = True
        self.last_now = 0.0
        self.reset(np.zeros(tr.N_ACTIONS))

    # -- state ------------------------------------------------------------------------------
    @property
    def mode(self) -> str:
        """classical-only (forced, or held by the guard), waiting (no weights yet) or interleaved."""
        if self.forced_classical or self.guard.holding:
            return "classical-only"
        return "waiting" if self.active is None else "interleaved"

    def report(self) -> dict:
        """Mode, weight version in force, counters, the guard and the per-stage latency summary."""
        return {"mode": self.mode, "weight_version": self.version,
                "pending_version": self.pending[1] if self.pending else None,
                "counters": vars(self.counters).copy(), "guard": self.guard.report(),
                "latency": self.telemetry.summary()}

    def _make_guard(self) -> Guard:
        e = self.cfg.edge
        return Guard(e.guard_window_steps, e.guard_settle_steps, e.guard_margin,
                     e.guard_margin_abs, e.guard_hold_steps, e.guard_regress_window_steps,
                     e.guard_regress_margin, e.guard_audit_every_steps, e.guard_audit_steps,
                     keys=len(self.cpg.values), allowance=e.guard_allow_steps)

    def warm_up(self) -> None:
        """Run every per-step path once (compiling the numba kernels), then start afresh.

        Role processes call it before their loop, so the first real step is not a multi-second
        compile on a machine whose kernel cache is cold.
        """
        saved = (self.active, self.version, self.previous, self.pending, self.forced_classical)
        counters, guard = self.counters, self.guard
        self.guard = self._make_guard()
        rng_state, offsets, index = self._rng.bit_generator.state, self._offsets.copy(), self._offset_index
        self.counters = EdgeCounters()
        if self.active is None:
            zeros = ActorWeights(tuple(np.zeros((o, i), np.float32) for i, o, _ in self.shape),
                                 tuple(np.zeros(o, np.float32) for _, o, _ in self.shape),
                                 tuple(a for *_, a in self.shape))
            self.active, self.forced_classical = zeros, False
        self.reset(np.zeros(tr.N_ACTIONS))
        for k in range(4):
            self.step(k, np.zeros(tr.N_ACTIONS), 0.0)
        self.active, self.version, self.previous, self.pending, self.forced_classical = saved
        self.counters, self.guard = counters, guard
        self._rng.bit_generator.state = rng_state
        self._offsets[:] = offsets
        self._offset_index = index
        self.telemetry.reset()
        self.cpg.reset()
        self.reset(np.zeros(tr.N_ACTIONS))

    def force_classical(self, on: bool) -> None:
        """Classical-only on every step (e.g. the cloud went silent); weights stay installed."""
        self.forced_classical = on or self.cfg.edge.actor_steps == 0

    def reset(self, phi: np.ndarray, step_index: int = 0) -> None:
        """Start a (new) life at sensor step ``step_index`` with the plant resting at ``phi``."""
        self.cpg.reset()
        self.controller.reset()
        self._save_adapted()
        self._alone = True
        self._phi[:] = 0.0  # at rest, unless the reading says otherwise with a valid angle
        if _copy_finite(np.asarray(phi, dtype=np.float64), self._phi):
            self.counters.bad_sensor += 1
        self.states.reset(self._phi)
        self._last_action[:] = 0.0
        self._origin = step_index  # sensor step that maps to CPG step 0
        self._next = step_index
        self._last_classical = step_index - 1

    # -- weights ----------------------------------------------------------------------------
    def offer_weights(self, blob: bytes | bytearray | memoryview, version: int) -> None:
        """Validate a blob off the step path and stage it for the next classical slot.

        Raises WeightBlobError (counted; the active weights stay) for a malformed blob, one that
        does not match the configured network, a version outside 1..MAX_VERSION, or one not
        newer than every version offered before (a rolled-back version is not taken again).
        """
        newest = self.newest_offered
        try:
            if not 1 <= version <= MAX_VERSION:
                raise WeightBlobError(f"weight version {version} outside 1..{MAX_VERSION}")
            if version <= newest:
                raise WeightBlobError(f"weight version {version} is not newer than {newest}")
            weights = decode_blob(blob, self.shape)
        except WeightBlobError:
            self.counters.rejected_blobs += 1
            raise
        self.pending = (weights, version)
        self.newest_offered = version

    def rollback(self) -> bool:
        """Stage the previous version for re-installation; False if there is none."""
        if self.previous is None:
            return False
        self.pending = self.previous
        self.counters.rollbacks += 1
        return True

    def _save_adapted(self) -> None:
        for saved, live in zip(self._adapted, self.controller.adapted, strict=True):
            np.copyto(saved, live)

    def _restore_adapted(self) -> None:
        """Condemned weights ran: the controller alone resumes with what it had adapted alone
        (an adaptive controller's model or gains, bent by the actor's stretch, would otherwise
        stay bent for thousands of steps: MRAC at load2-20hz, docs/learning.md)."""
        for saved, live in zip(self._adapted, self.controller.adapted, strict=True):
            np.copyto(live, saved)

    def _install(self) -> None:
        weights, version = self.pending
        if self.active is not None:
            self.previous = (self.active, self.version)
        self.active, self.version = weights, version
        self.pending = None
        self.counters.installs += 1

    # -- the step ---------------------------------------------------------------------------
    def take_applied(self, step_index: int, applied) -> int:
        """The plant's word on the action it integrated over the step before reading
        ``step_index`` (the SENSOR's applied action), before ``step`` takes that reading.

        After a missed deadline the plant held an older action. The state history (Eq. 76's
        a^n) and the controller's model (MRAC's regressor) then take the applied one, and the
        code says what the row of the node's last step (``amended_step``) should become:
        AS_CHOSEN (keep it), AMENDED (``amended_action``, in the row's terms), UNWRITABLE (drop
        the row) or INVALID (not an action in [-1, 1]: ignored, counted). A stale reading, or
        the first of a life, is AS_CHOSEN: there is nothing of this life to amend.
        """
        if step_index < self._next or self._next == self._origin:
            return AS_CHOSEN
        code = amend_applied(applied, self._held, self._mode)
        if code == INVALID:
            self.counters.bad_applied += 1
            return code
        if code != AS_CHOSEN:
            self.counters.unapplied += 1
            self.controller.observe(self._last_action)
        # the last step's action was never applied if something else was held after it (the
        # plant only changes its action for an ACTION on time); past MAX_AMEND_GAP readings
        # lost, the plant's watchdog may have put zero torque in between: the row stays
        self.amended_step = self._next - 1
        return code if step_index - self.amended_step <= MAX_AMEND_GAP else AS_CHOSEN

    def step(self, step_index: int, phi: np.ndarray, now: float) -> np.ndarray:
        """Choose the action for sensor step ``step_index``; the row is in ``self.transition``."""
        c = self.counters
        timer = self._timer
        if timer:  # the last reading's stages, binned in one call (edge/telemetry.py)
            self.telemetry.flush()
        t0 = timer() if timer else 0
        if step_index < self._next:  # duplicate or reordered: keep the last action
            c.stale_steps += 1
            return self.action
        self.last_now = now
        c.steps += 1
        bad = _copy_finite(phi, self._phi)  # a non-finite reading: hold the last good one
        if bad:
            c.bad_sensor += bad
        phi = self._phi
        cpg = self.cpg
        gap = step_index - self._origin - cpg.step
        if gap > MAX_SKIP:  # not a few lost readings: a new start (or a hostile step number)
            c.resyncs += 1
            self.reset(phi, step_index)
            gap = 0
        for _ in range(gap):  # lost readings: keep the reference in time
            cpg.advance()
        c.skipped_steps += gap
        self._next = step_index + 1
        ref = cpg.current
        t1 = timer() if timer else 0

        row = self.transition
        cost, level = _cost_and_level(ref, phi, self.cost_scale)
        row[tr.COST] = cost
        damage = is_damage(ref, phi, self.damage_limit)
        row[tr.DAMAGE] = 1.0 if damage else 0.0
        if damage:
            c.damage += 1
        guard = self.guard
        if guard.enabled:  # the cost of the actions so far, before this step's
            in_force = self.active is not None and not self.forced_classical
            event = guard.observe(cost, level, in_force, self.version, step_index, cpg.hold_draw)
            if event == TRIP:
                self._restore_adapted()
                c.guard_trips += 1
                c.guard_regressions = guard.regressions
            elif event == PROBE:
                c.guard_probes += 1
            elif event == AUDIT:
                c.guard_audits += 1
        t2 = timer() if timer else 0

        self.states.push(phi, self._last_action)
        self.states.build(cpg.window, self.state)
        self.controller.measure(phi)
        t3 = timer() if timer else 0

        action = self.action
        alone = self.forced_classical or guard.holding or self.active is None
        if self._alone and not alone:  # the actor begins: what the controller adapted alone
            self._save_adapted()
        self._alone = alone
        actor_slot = (not alone
                      and (step_index - self._origin) % self.cycle >= self.classical_steps)
        if actor_slot:
            shielded = self.shield_rad > 0.0 and is_damage(ref, phi, self.shield_rad)
            direct = self._mode == 0
            if not direct:  # the controller runs every step; the actor adjusts its action
                self._classical(step_index, ref, phi, action, perturb=False)
            if not shielded:
                self.actor.infer(self.active, self.state, action)
                if self._gain:
                    self._row_action[:] = action
            if not shielded and _apply_actor(action, self._base, self._mode):
                source = tr.SOURCE_ACTOR
                c.actor += 1
            else:
                if not direct:
                    action[:] = self._base
                    if self._gain:
                        self._row_action[:] = 0.0
                else:
                    self._classical(step_index, ref, phi, action, perturb=False)
                source = tr.SOURCE_FALLBACK
                if shielded:
                    c.shielded += 1
                else:
                    c.fallbacks += 1
            t4 = timer() if timer else 0
            if timer:
                self.telemetry.pending[self._stage["actor"]] = t4 - t3
        else:
            installing = self.pending is not None
            if installing:
                self._install()
            t4 = timer() if timer else 0
            if installing and timer:
                self.telemetry.pending[self._stage["weight_install"]] = t4 - t3
            if installing:  # ε_TICP only with weights in force: without, the controller alone
                alone = self.forced_classical or guard.holding
            self._classical(step_index, ref, phi, action, perturb=not alone)
            if not alone:
                source = tr.SOURCE_CLASSICAL
            else:  # a hold after a trip says so: the cloud's composer ends its segment
                source = tr.SOURCE_HELD if guard.tripped else tr.SOURCE_ALONE
            c.classical += 1
            t5 = timer() if timer else 0
            if timer:
                self.telemetry.pending[self._stage["classical"]] = t5 - t4
            t4 = t5
        self.controller.observe(action)
        self._last_action[:] = action

        row[tr.STEP] = step_index
        row[tr.SOURCE] = source
        row[tr.VERSION] = self.version
        # what the learner sees as the action: the action itself (direct), the deviation from
        # the controller's own action (residual), or the gain change u of a = base (1 + u)
        if self._mode == 1:
            np.subtract(action, self._base, out=self._row_action)
        elif self._mode == 0:
            self._row_action[:] = action
        t5 = timer() if timer else 0
        cpg.advance()
        if timer:
            t6 = timer()
            pending, stage = self.telemetry.pending, self._stage
            pending[stage["cpg"]] = (t1 - t0) + (t6 - t5)
            pending[stage["cost"]] = t2 - t1
            pending[stage["state"]] = t3 - t2
        return action

    def _classical(self, step_index: int, ref: np.ndarray, phi: np.ndarray, action: np.ndarray,
                   perturb: bool) -> None:
        dt = (step_index - self._last_classical) * self.dt
        self._last_classical = step_index
        self.controller.act(ref, self.cpg.next, phi, dt, action)
        self._base[:] = action
        if perturb and self.ticp > 0.0:
            if self._offset_index == TICP_BLOCK:
                self._refill_offsets()
            offsets = self._offsets[self._offset_index]
            if self._gain:
                self._row_action[:] = offsets
            _perturb_clamp(action, offsets, self.ticp_relative)
            self._offset_index += 1
        elif self._gain:
            self._row_action[:] = 0.0

    def _refill_offsets(self) -> None:
        g = self._offsets
        eps = self.ticp
        self._rng.random(out=g)
        g *= 2.0 * eps
        g -= eps
        self._offset_index = 0
