"""Classical controllers behind one interface, and their registry (PID, APID, MRAC)."""

from __future__ import annotations

from crl2rt.config import ControllersConfig
from crl2rt.control.controllers.apid import AdaptivePID
from crl2rt.control.controllers.base import Controller
from crl2rt.control.controllers.mrac import MRAC
from crl2rt.control.controllers.pid import PID
from crl2rt.errors import ConfigError
from crl2rt.paper import CONTROLLERS as NAMES

# keyed by paper.CONTROLLERS (the one list of names, in its order), each class by its ``name``
_CLASSES = {cls.name: cls for cls in (PID, AdaptivePID, MRAC)}
CONTROLLERS: dict[str, type[Controller]] = {name: _CLASSES[name] for name in NAMES}


def make_controller(name: str, cfg: ControllersConfig) -> Controller:
    """The controller registered as ``name`` with its gains from ``cfg``."""
    if name not in CONTROLLERS:
        raise ConfigError("controller", name, f"valid controllers are {sorted(CONTROLLERS)}")
    return CONTROLLERS[name](getattr(cfg, name))


__all__ = ["CONTROLLERS", "MRAC", "PID", "AdaptivePID", "Controller", "make_controller"]
