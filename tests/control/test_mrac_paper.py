"""mrac-paper: the MRAC code with the paper-level parameters of controllers.mrac_paper.

It must be the same class as ``mrac``, differ from it in the documented parameter only, leave
``mrac`` as it was, and land MRAC alone within x1.5 of the paper's Table 11 MRAC column
(docs/learning.md, "A paper-level MRAC").
"""

from __future__ import annotations

import dataclasses

from crl2rt.config import load_config
from crl2rt.control.controllers import MRAC, make_controller
from crl2rt.paper import CONTROLLERS, paper_traditional_cost

# what the calibration changed, and to what: everything else is mrac's
CALIBRATED = {"feedforward_gain": 0.005}


def test_mrac_paper_is_a_registered_name_built_from_the_mrac_class(cfg):
    assert "mrac-paper" in CONTROLLERS
    ctrl = make_controller("mrac-paper", cfg.controllers)
    assert type(ctrl) is MRAC
    assert ctrl.cfg is cfg.controllers.mrac_paper
    assert cfg.for_controller("mrac-paper").edge.controller == "mrac-paper"


def test_mrac_paper_differs_from_mrac_only_in_the_documented_parameters(cfg):
    mrac = dataclasses.asdict(cfg.controllers.mrac)
    paper = dataclasses.asdict(cfg.controllers.mrac_paper)
    assert mrac.keys() == paper.keys()
    assert {k: paper[k] for k in paper if paper[k] != mrac[k]} == CALIBRATED
    # and mrac keeps its own feedforward (the harder row beyond the paper)
    assert cfg.controllers.mrac.feedforward_gain == 0.5


def test_mrac_paper_feedforward_is_the_calibrated_parameter():
    from crl2rt.config import schema_rows

    sources = {key: source for key, _, source in schema_rows()}
    assert sources["controllers.mrac_paper.feedforward_gain"] == "calibrated"
    assert sources["controllers.mrac.feedforward_gain"] == "assumed"


def test_an_override_of_mrac_paper_leaves_mrac_alone():
    cfg = load_config(overrides={"controllers.mrac_paper.feedforward_gain": 0.1})
    assert make_controller("mrac-paper", cfg.controllers).cfg.feedforward_gain == 0.1
    assert make_controller("mrac", cfg.controllers).cfg == load_config().controllers.mrac


def test_mrac_paper_alone_lands_within_x1_5_of_the_papers_mrac_at_load2_20hz():
    """The quick preset's classical cell (20 000 steps, seed 0): load2-20hz is where the
    feedforward matters most (0 gives x1.56, 0.02 gives x0.65), so this fails both ways.
    Our mrac alone there is about x0.11."""
    from crl2rt.drivers.classical import run_classical

    cfg = load_config(condition="load2-20hz").for_controller("mrac-paper")
    run = run_classical(cfg, "mrac-paper", 20_000)
    ratio = run.cost_last_quarter() / paper_traditional_cost("mrac-paper", "load2-20hz")
    assert run.damage_events == 0
    assert 1 / 1.5 <= ratio <= 1.5, ratio
