"""Figures quoted from the CRL2RT paper, for side-by-side comparison (never used as results)."""

from __future__ import annotations

# Table 11: last-quarter cost, (traditional control, CRL mode), per controller and condition.
TABLE11: dict[str, dict[str, tuple[float, float]]] = {
    "pid": {
        "load1-20hz": (0.022087, 0.020808), "load1-40hz": (0.060237, 0.034895),
        "load1-60hz": (0.137391, 0.06548), "load2-20hz": (0.019569, 0.017646),
        "load2-40hz": (0.070401, 0.033128), "load2-60hz": (0.134749, 0.052894),
    },
    "apid": {
        "load1-20hz": (0.042419, 0.034899), "load1-40hz": (0.063518, 0.040488),
        "load1-60hz": (0.083435, 0.068146), "load2-20hz": (0.039932, 0.02389),
        "load2-40hz": (0.063286, 0.033169), "load2-60hz": (0.096686, 0.046247),
    },
    "mrac": {
        "load1-20hz": (0.01303, 0.035438), "load1-40hz": (0.077608, 0.052866),
        "load1-60hz": (0.136805, 0.080656), "load2-20hz": (0.013174, 0.02836),
        "load2-40hz": (0.074944, 0.053581), "load2-60hz": (0.134046, 0.085128),
    },
}

CONDITIONS = ("load1-20hz", "load1-40hz", "load1-60hz", "load2-20hz", "load2-40hz", "load2-60hz")
# The Table 11 row each of our controllers is compared with. "mrac-paper" is our MRAC code with
# the parameters of controllers.mrac_paper (configs/default.yaml): a paper-level baseline,
# calibrated on MRAC alone to land within x1.5 of the paper's MRAC column, so it is compared
# with the paper's MRAC row as "mrac" is.
PAPER_ROW = {"pid": "pid", "apid": "apid", "mrac": "mrac", "mrac-paper": "mrac"}
# The one list of classical-controller names: the paper's three in its order, then ours;
# control.controllers registers one under each, configured by controllers.<config_key(name)>.
CONTROLLERS = tuple(PAPER_ROW)
# The matrix's controllers unless others are asked for: the paper's three (mrac-paper adds six
# CRL2RT cells, a third more wall time; `--controllers mrac-paper` runs them)
MATRIX_CONTROLLERS = tuple(TABLE11)


def config_key(controller: str) -> str:
    """The controller's section under ``controllers`` in the config ("mrac-paper": mrac_paper)."""
    return controller.replace("-", "_")


def paper_costs(controller: str, condition: str) -> tuple[float, float]:
    """The paper's Table 11 (traditional control, CRL mode) costs our controller is compared with."""
    return TABLE11[PAPER_ROW[controller]][condition]


def paper_traditional_cost(controller: str, condition: str) -> float:
    """The paper's 'Traditional Control' last-quarter cost for that cell."""
    return paper_costs(controller, condition)[0]
