"""Classical controllers behind one interface, and their registry (PID, APID, MRAC, MRAC-paper)."""

from __future__ import annotations

from crl2rt.config import ControllersConfig
from crl2rt.control.controllers.apid import AdaptivePID
from crl2rt.control.controllers.base import Controller
from crl2rt.control.controllers.mrac import MRAC
from crl2rt.control.controllers.pid import PID
from crl2rt.errors import ConfigError
from crl2rt.paper import CONTROLLERS as NAMES
from crl2rt.paper import config_key

# keyed by paper.CONTROLLERS (the one list of names, in its order). "mrac-paper" is the MRAC
# class with the parameters of controllers.mrac_paper: the same code, another configuration.
_CLASSES = {cls.name: cls for cls in (PID, AdaptivePID, MRAC)}
_CLASSES["mrac-paper"] = MRAC
CONTROLLERS: dict[str, type[Controller]] = {name: _CLASSES[name] for name in NAMES}


def make_controller(name: str, cfg: ControllersConfig) -> Controller:
    """The controller registered as ``name`` with its gains from ``cfg`` (section
    ``config_key(name)``)."""
    if name not in CONTROLLERS:
        raise ConfigError("controller", name, f"valid controllers are {sorted(CONTROLLERS)}")
    return CONTROLLERS[name](getattr(cfg, config_key(name)))


__all__ = ["CONTROLLERS", "MRAC", "PID", "AdaptivePID", "Controller", "make_controller"]
