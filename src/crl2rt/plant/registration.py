"""Registers crl2rt's Gymnasium environments (idempotent)."""

from __future__ import annotations

ENV_ID = "crl2rt/TandemWing-v0"
MAX_EPISODE_STEPS = 20_000  # 10 s of plant time at 2000 Hz


def register_envs() -> None:
    """Register ``crl2rt/TandemWing-v0`` with Gymnasium once per process."""
    from gymnasium.envs.registration import register, registry

    if ENV_ID in registry:
        return
    register(
        id=ENV_ID,
        entry_point="crl2rt.plant.env:TandemWingEnv",
        max_episode_steps=MAX_EPISODE_STEPS,
    )
