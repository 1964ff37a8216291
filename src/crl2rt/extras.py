"""The optional extras of pyproject.toml: which are installed, and the error naming what to install.

Checked by module lookup, without importing them, so that a command refuses in one line before
any work starts (exit 2, as every Crl2rtError), rather than failing later inside a worker.
"""

from __future__ import annotations

import importlib.util

from crl2rt.errors import Crl2rtError

# extra -> (the module it provides, its package's name)
EXTRAS = {"cloud": ("torch", "torch"), "rl": ("stable_baselines3", "stable-baselines3"),
          "ray": ("ray", "ray")}


def missing_extras(*extras: str) -> list[str]:
    """Those of ``extras`` whose module is not installed (found without importing it)."""
    return [e for e in extras if importlib.util.find_spec(EXTRAS[e][0]) is None]


def require_extras(what: str, *extras: str, hint: str = "") -> None:
    """Raise a one-line Crl2rtError naming what to install when any of ``extras`` is missing."""
    missing = missing_extras(*extras)
    if not missing:
        return
    names = ",".join(missing)
    packages = " and ".join(EXTRAS[e][1] for e in missing)
    setup = ",".join(e for e in (*EXTRAS, "dev") if e in ("cloud", "dev", *missing))
    raise Crl2rtError(f"{what} needs {packages}: install crl2rt[{names}] (pip install -e '.[{names}]', "
                      f"or CRL2RT_EXTRAS={setup} bash scripts/setup.sh){hint}")


def require_torch(what: str) -> None:
    """Raise "``what`` needs torch: install crl2rt[cloud] ..." (a Crl2rtError) without torch."""
    require_extras(what, "cloud")
