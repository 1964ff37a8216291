"""The figures say what they draw: cost.png's title and legend, latency.png's CCDF tail."""

from __future__ import annotations

import numpy as np

from crl2rt.plots import cost_figure, latency_figure, plot_cost_over_time, plot_latency


def _log(n=4000, installs=()):
    rng = np.random.default_rng(0)
    source = (np.arange(n) % 2).astype(np.int8)
    version = np.zeros(n, dtype=np.int64)
    for at in installs:
        version[at:] += 1
    return rng.uniform(0.01, 0.05, n), source, version


def test_cost_title_says_no_weights_were_installed_when_none_were():
    ax = cost_figure(*_log()).axes[0]
    assert "no weights installed" in ax.get_title() and "weight installs" not in ax.get_title()


def test_cost_title_counts_the_installs_drawn():
    assert "2 weight installs" in cost_figure(*_log(installs=(1000, 3000))).axes[0].get_title()


def test_classical_alone_is_a_labelled_curve_beside_the_two_sources(tmp_path):
    cost, source, version = _log()
    ax = cost_figure(cost, source, version, baseline=cost * 1.5).axes[0]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert [label.split(" (")[0] for label in labels] == ["classical alone", "classical steps",
                                                            "actor steps"]
    assert "classical alone" in ax.get_title()
    assert plot_cost_over_time(cost, source, version, tmp_path / "cost.png", baseline=cost).stat().st_size


def test_latency_ccdf_reaches_the_slowest_step_on_log_axes(tmp_path):
    edges = np.geomspace(1, 10_000, 101)
    counts = np.zeros(100, dtype=int)
    counts[30], counts[90] = 19_999, 1  # one step in the far tail, 4.0-4.5 ms
    stats = {"median_us": 16.0, "p99_us": 17.0, "p999_us": 18.0, "max_us": 4300.0}
    ax = latency_figure(edges, counts, stats).axes[0]
    x, y = ax.lines[0].get_data()
    assert ax.get_xscale() == ax.get_yscale() == "log"
    assert x[-1] >= 4300 and y[-1] == 1 / 20_000 and y[0] == 1.0  # the tail is a visible step
    assert plot_latency(edges, counts, stats, tmp_path / "latency.png").stat().st_size > 0
