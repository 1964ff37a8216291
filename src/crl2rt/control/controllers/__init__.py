"""Classical controllers behind one interface, and their registry (PID, APID, MRAC)."""

from __future__ import annotations

from crl2rt.config import ControllersConfig
from crl2rt.control.controllers.apid import AdaptivePID
from crl2rt.control.controllers.base import Controller
from crl2rt.control.controllers.mrac import MRAC
from crl2rt.control.controllers.pid import PID
from crl2rt.errors import ConfigError

CONTROLLERS: dict[str, type[Controller]] = {"pid": PID, "apid": AdaptivePID, "mrac": MRAC}


def make_controller(name: str, cfg: ControllersConfig) -> Controller:
    """The controller registered as ``name`` with its gains from ``cfg``."""
    if name not in CONTROLLERS:
        raise ConfigError("controller", name, f"valid controllers are {sorted(CONTROLLERS)}")
    return CONTROLLERS[name](getattr(cfg, name))


__all__ = ["CONTROLLERS", "MRAC", "PID", "AdaptivePID", "Controller", "make_controller"]
