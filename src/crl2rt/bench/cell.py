"""``crl2rt bench cell``: where a CRL2RT cell's wall time goes, against its parts' floors.

One CRL2RT life of the experiment matrix (the preset's config, the three role cores in
process, ``sync`` pacing, as ``crl2rt experiment`` runs it), its time split by the driver
(drivers/inprocess.py, ``clock_ns``): the plant core's datagrams (integration included), the
edge core's, the cloud core's (the rows in) and the learner's updates; the rest is the driver
and the timers. The floors, measured in the same run by experiment/speed.py before and after the
life (the mean of the two medians): the bare edge step (classical only), plant step and learner update,
times the life's steps and updates. ``vs_floor`` = wall / the floors' sum: what the role cores,
the wire and the driver cost above the compute a cell cannot avoid; per part, ``<part>_vs_floor``.
"""

from __future__ import annotations

import time
from typing import Any

from crl2rt.experiment.cells import cells_for
from crl2rt.experiment.speed import measure


def _floors(first: dict, second: dict) -> dict[str, float]:
    """The mean of the two speed measurements' medians, in seconds per step or update."""
    def mid(key: str, scale: float) -> float:
        return (first[key] + second[key]) / 2 * scale

    return {"edge": mid("edge_step_us", 1e-6), "plant": mid("plant_step_us", 1e-6),
            "train": mid("learner_update_ms", 1e-3)}


def run(steps: int = 16_000, condition: str = "load1-60hz", controller: str = "pid",
        preset: str = "paper", seed: int = 0, progress=None) -> dict[str, Any]:
    from crl2rt.drivers import inprocess

    cell = next(c for c in cells_for(preset, seeds=(seed,), conditions=(condition,),
                                     controllers=(controller,), steps=steps, rl_agents=())
                if c.mode == "crl2rt")
    cfg = cell.config()
    before = measure()
    started = time.perf_counter()
    log = inprocess.run(cfg, controller, steps, pacing="sync", device="cpu",
                        clock_ns=time.perf_counter_ns,
                        progress=(lambda n, _info: progress(n)) if progress else None)
    wall = time.perf_counter() - started
    after = measure()
    spent = dict(log.wire["spent_s"])
    spent["rest"] = wall - sum(spent.values())
    per = _floors(before, after)
    floor = {"edge": per["edge"] * steps, "plant": per["plant"] * steps,
             "train": per["train"] * log.updates}
    report: dict[str, Any] = {
        "preset": preset, "condition": condition, "controller": controller, "seed": seed,
        "steps": steps, "updates": log.updates, "wall_s": wall, "us_per_step": wall / steps * 1e6,
        "spent_s": spent, "share": {k: v / wall for k, v in spent.items()},
        "floor_s": floor, "floor_per": per, "vs_floor": wall / sum(floor.values()),
        "speed_before": before, "speed_after": after,
    }
    for part in floor:
        report[f"{part}_vs_floor"] = spent[part] / floor[part] if floor[part] else None
    return report
