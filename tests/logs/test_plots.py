"""The run's pictures: flown paths drawn over the plan's own figure, in its projection."""

from __future__ import annotations

import numpy as np
from run_samples import FlightModel, write_run

from logs.analysis import analyze
from logs.plots import deviation_figure, paths_figure, tether_figure
from logs.rundata import load_mcap


def test_a_perfect_flight_is_drawn_on_top_of_its_plan(tmp_path) -> None:
    model = FlightModel(asv_cross_m=0.0, asv_heave_m=0.0, auv_lag_s=0.0, estimate_error={"asv": (0, 0, 0), "auv": (0, 0, 0)})
    path = tmp_path / "perfect.mcap"
    write_run(path, model, other_telemetry=False)
    analysis = analyze(load_mcap(path))
    fig = paths_figure(analysis)
    top, side = fig.axes[0], fig.axes[1]
    for ax in (top, side):
        for v in ("asv", "auv"):
            planned = next(line for line in ax.get_lines() if line.get_gid() == f"path-{v}")
            px, py = planned.get_xdata(), planned.get_ydata()
            flown = [line for line in ax.get_lines() if line.get_label().startswith(f"{v.upper()} flown (estimate)")]
            if ax is side:  # the side view's flown lines carry no label: the same style, after the top view's
                flown = [line for line in ax.get_lines() if line.get_linestyle() == ":" and line.get_color() == ("navy" if v == "asv" else "saddlebrown")]
            assert flown, (v, [line.get_label() for line in ax.get_lines()])
            fx, fy = flown[0].get_xdata(), flown[0].get_ydata()
            # Every flown point lies on the planned polyline (to a few mm).
            d = np.min(np.hypot(fx[:, None] - px[None, :], fy[:, None] - py[None, :]), axis=1)
            assert np.percentile(d, 95) < 0.02, (v, ax.get_title(), np.percentile(d, 95))


def test_deviation_and_tether_figures_have_their_series(tmp_path) -> None:
    path = tmp_path / "run.mcap"
    write_run(path, FlightModel(), other_telemetry=False)
    analysis = analyze(load_mcap(path))
    dev = deviation_figure(analysis)
    assert len(dev.axes[0].get_lines()) == 2 * 3 + 1  # north/east/down x (truth, estimate), and zero
    teth = tether_figure(analysis)
    ratio = [line for line in teth.axes[0].get_lines() if line.get_label().startswith("distance / length")]
    assert len(ratio) == 2 and max(np.max(line.get_ydata()) for line in ratio) < 1.0
