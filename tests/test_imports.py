"""What each process imports: the edge loads no Gymnasium, torch or SciPy of its own, and the
Gymnasium env is registered after ``import crl2rt`` whichever of the two is imported first."""

from __future__ import annotations

import json
import subprocess
import sys


def _modules_after(code: str) -> set[str]:
    """The names in sys.modules of a fresh interpreter after running ``code``."""
    script = f"{code}\nimport json, sys\nprint(json.dumps(sorted(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True)
    return set(json.loads(out.stdout.splitlines()[-1]))


def _of(package: str, modules: set[str]) -> set[str]:
    return {m for m in modules if m == package or m.startswith(package + ".")}


def test_the_edge_node_protocol_and_control_import_no_gymnasium_torch_or_scipy():
    """numba imports the bare scipy package to check its version; nothing of SciPy beyond that."""
    edge = _modules_after("import crl2rt.edge.node, crl2rt.protocol, crl2rt.control")
    assert not _of("gymnasium", edge) and not _of("torch", edge) and not _of("matplotlib", edge)
    assert _of("scipy", edge) <= _of("scipy", _modules_after("import numba"))
    assert "scipy.integrate" not in edge


def test_the_env_is_registered_whichever_is_imported_first():
    make = "env = gymnasium.make('crl2rt/TandemWing-v0'); assert env.spec.max_episode_steps == 20000"
    for order in ("import crl2rt\nimport gymnasium", "import gymnasium\nimport crl2rt"):
        subprocess.run([sys.executable, "-c", f"{order}\n{make}"], check=True)
