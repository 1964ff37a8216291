"""Registers crl2rt's Gymnasium environments, without importing Gymnasium for those who never use it.

``import crl2rt`` calls :func:`register_when_gymnasium_loads`: if Gymnasium is already imported
the environment is registered at once; otherwise a one-shot import hook registers it the moment
Gymnasium finishes importing. Either way ``gymnasium.make("crl2rt/TandemWing-v0")`` works after
``import crl2rt``, in whichever order the two are imported, and a process that never imports
Gymnasium (the edge, the plant) never loads it.
"""

from __future__ import annotations

import importlib.abc
import importlib.util
import sys

ENV_ID = "crl2rt/TandemWing-v0"
MAX_EPISODE_STEPS = 20_000  # 10 s of plant time at 2000 Hz


def register_envs() -> None:
    """Register ``crl2rt/TandemWing-v0`` with Gymnasium once per process (imports Gymnasium)."""
    from gymnasium.envs.registration import register, registry

    if ENV_ID in registry:
        return
    register(
        id=ENV_ID,
        entry_point="crl2rt.plant.env:TandemWingEnv",
        max_episode_steps=MAX_EPISODE_STEPS,
    )


class _AfterGymnasium(importlib.abc.MetaPathFinder):
    """Finds ``gymnasium`` as the other finders do, and registers the envs once it has loaded."""

    def find_spec(self, fullname, path=None, target=None):
        if fullname != "gymnasium":
            return None
        sys.meta_path.remove(self)  # one shot; also keeps find_spec below from finding us
        spec = importlib.util.find_spec(fullname)
        if spec is None or spec.loader is None or not hasattr(spec.loader, "exec_module"):
            return spec
        exec_module = spec.loader.exec_module

        def exec_then_register(module) -> None:
            exec_module(module)
            register_envs()

        spec.loader.exec_module = exec_then_register  # this spec's loader instance only
        return spec


def register_when_gymnasium_loads() -> None:
    """Register now if Gymnasium is imported, else as soon as it is (idempotent)."""
    if "gymnasium" in sys.modules:
        register_envs()
    elif not any(isinstance(f, _AfterGymnasium) for f in sys.meta_path):
        sys.meta_path.insert(0, _AfterGymnasium())
