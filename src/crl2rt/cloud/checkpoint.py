"""Checkpoint and resume of the whole learner, without pickling arbitrary objects.

One file written by ``torch.save`` holding only tensors, numbers, strings, lists and dicts:
actor and critic weights, both Lion states, the replay ring and its generator, the composer
(best weights, previous segment, phase counters, its NumPy generator state), the fit of the
level exponent, the segment's costs, the weights the edge runs and their sum over the segment,
counters, the weight version, torch's RNG state and the config hash. ``load`` reads it with
``torch.load(weights_only=True)`` (no code can run from the file) and refuses a checkpoint
made under another config.
"""

from __future__ import annotations

import dataclasses
import pickle  # only for its exception type: loading is weights_only
from pathlib import Path

import numpy as np
import torch

from crl2rt.cloud.learner import Learner
from crl2rt.errors import Crl2rtError

FORMAT = 2  # 2: the composer's levels and the level fit


class CheckpointError(Crl2rtError):
    """A checkpoint that cannot be read or does not belong to this configuration."""


def _tensor(value):
    return None if value is None else torch.from_numpy(np.asarray(value, dtype=np.float64))


def save(learner: Learner, path: str | Path) -> Path:
    comp = learner.composer.state_dict()
    for key in ("best_theta", "theta_start"):
        comp[key] = _tensor(comp[key])
    state = {
        "format": FORMAT, "config_hash": learner.cfg.hash(),
        "actor": learner.actor.state_dict(), "critic": learner.critic.state_dict(),
        "actor_opt": learner.actor_opt.state_dict(), "critic_opt": learner.critic_opt.state_dict(),
        "replay": learner.replay.state_dict(), "composer": comp,
        "level_fit": None if learner.level_fit is None else learner.level_fit.state_dict(),
        "segment_costs": _tensor(learner.segment_costs),
        "segment_levels": _tensor(learner.segment_levels),
        "live_theta": _tensor(learner.live_theta), "ran_sum": _tensor(learner.ran_sum),
        "live_rows": learner.live_rows,
        "counters": dataclasses.asdict(learner.counters), "version": learner.version,
        "torch_rng": torch.get_rng_state(),
    }
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    torch.save(state, tmp)
    tmp.replace(path)  # atomic: a crash never leaves half a checkpoint
    return path


def load(learner: Learner, path: str | Path) -> Learner:
    try:
        state = torch.load(Path(path), map_location=learner.device, weights_only=True)
    except (OSError, RuntimeError, ValueError, EOFError, pickle.UnpicklingError) as exc:
        raise CheckpointError(f"cannot read checkpoint {path}: {exc}") from exc
    if not isinstance(state, dict) or state.get("format") != FORMAT:
        raise CheckpointError(f"{path} is not a crl2rt learner checkpoint (format {FORMAT})")
    if state["config_hash"] != learner.cfg.hash():
        raise CheckpointError(f"{path} was made under config {state['config_hash']}, "
                              f"this run's config is {learner.cfg.hash()}")
    learner.actor.load_state_dict(state["actor"])
    learner.critic.load_state_dict(state["critic"])
    learner.actor_opt.load_state_dict(state["actor_opt"])
    learner.critic_opt.load_state_dict(state["critic_opt"])
    learner.replay.load_state_dict(state["replay"])
    comp = dict(state["composer"])
    for key in ("best_theta", "theta_start"):
        comp[key] = None if comp[key] is None else comp[key].cpu().numpy()
    learner.composer.load_state_dict(comp)
    if learner.level_fit is not None:
        learner.level_fit.load_state_dict(state["level_fit"])
    learner.segment_costs[:] = state["segment_costs"].cpu().numpy()
    learner.segment_levels[:] = state["segment_levels"].cpu().numpy()
    learner.live_theta = state["live_theta"].cpu().numpy()
    learner.ran_sum = state["ran_sum"].cpu().numpy()
    learner.live_rows = int(state["live_rows"])
    learner.counters = type(learner.counters)(**state["counters"])
    learner.version = int(state["version"])
    torch.set_rng_state(state["torch_rng"].cpu())
    return learner
