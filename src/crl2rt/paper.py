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
# The one list of classical-controller names, in the paper's order; control.controllers
# registers one class under each.
CONTROLLERS = tuple(TABLE11)


def paper_traditional_cost(controller: str, condition: str) -> float:
    """The paper's 'Traditional Control' last-quarter cost for that cell."""
    return TABLE11[controller][condition][0]
