"""``bench plant`` reports the keys the issue names, with the ratio computed in the same run."""

from __future__ import annotations

import pytest

from crl2rt.bench import plant


@pytest.mark.slow
def test_bench_plant_report_keys_and_consistency():
    report = plant.run(seconds=0.05, conditions=["load2-60hz"])
    row = report["conditions"][0]
    for key in ("scipy_step_us", "fast_step_us", "speedup", "max_phi_dev_rad", "max_theta_dev_rad"):
        assert key in report and key in row
    assert row["speedup"] == pytest.approx(row["scipy_step_us"] / row["fast_step_us"])
    assert row["fast_step_us"] < row["scipy_step_us"]
