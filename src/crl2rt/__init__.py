"""crl2rt: real-time cloud/edge reinforcement-learning control of a tandem-wing platform.

Importing the package registers the Gymnasium environment ``crl2rt/TandemWing-v0``.
"""

from __future__ import annotations

__version__ = "0.1.0"

from crl2rt.plant.registration import register_envs

register_envs()

__all__ = ["__version__"]
