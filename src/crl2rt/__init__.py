"""crl2rt: real-time cloud/edge reinforcement-learning control of a tandem-wing platform.

Importing the package makes ``gymnasium.make("crl2rt/TandemWing-v0")`` work without importing
Gymnasium itself: the environment is registered when Gymnasium is (or already was) imported
(``plant/registration.py``), so the edge and plant processes load only what they use.
"""

from __future__ import annotations

__version__ = "0.1.0"

from crl2rt.plant.registration import register_when_gymnasium_loads

register_when_gymnasium_loads()

__all__ = ["__version__"]
