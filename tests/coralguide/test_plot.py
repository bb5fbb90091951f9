"""Plan plots: a PNG with a top view and a side view of paths, obstacles and tether."""

from __future__ import annotations

import copy
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from plan_samples import make_plan

from coralguide.export import PlanError
from coralguide.plot import plan_figure, plot_plan

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _png_size(data: bytes) -> tuple[int, int]:
    assert data[:8] == PNG_SIGNATURE
    length, kind = struct.unpack(">I4s", data[8:16])
    assert kind == b"IHDR" and length == 13
    return struct.unpack(">II", data[16:24])


def _drawn(fig) -> int:
    return sum(len(ax.patches) + len(ax.lines) + len(ax.collections) for ax in fig.axes)


def _by_gid(ax, gid: str) -> list:
    return [a for a in [*ax.lines, *ax.patches] if a.get_gid() == gid]


@pytest.mark.parametrize("shape, grid", [("straight", False), ("curved", True)])
def test_writes_a_valid_png_of_sane_size(tmp_path: Path, shape: str, grid: bool) -> None:
    out = tmp_path / "figs" / "plan.png"
    plot_plan(make_plan(shape, seabed_grid=grid, hold_s=2.0), out)
    data = out.read_bytes()
    width, height = _png_size(data)
    assert 800 <= width <= 4000 and 400 <= height <= 3000
    assert width > height, "two views side by side"
    assert data.endswith(b"\x00\x00\x00\x00IEND\xaeB`\x82"), "complete file, closed by its IEND chunk"
    assert len(data) > 20_000, "a drawing, not an empty canvas"


def test_obstacles_are_drawn_in_both_views() -> None:
    with_obstacles = make_plan(obstacles=True)
    without = make_plan(obstacles=False)
    fig_with, fig_without = plan_figure(with_obstacles), plan_figure(without)
    assert _drawn(fig_with) > _drawn(fig_without)
    top, side = fig_with.axes[:2]
    n = len(with_obstacles["obstacles"])
    assert len(_by_gid(top, "obstacle")) == n and len(_by_gid(side, "obstacle")) == n
    assert _by_gid(fig_without.axes[0], "obstacle") == []


def test_obstacle_footprints_sit_where_the_plan_puts_them() -> None:
    plan = make_plan()
    top = plan_figure(plan).axes[0]
    patches = _by_gid(top, "obstacle")
    box, cylinder, sphere = plan["obstacles"]
    # Top view: x is east, y is north.
    x0, y0 = patches[0].get_xy()
    assert (x0, y0) == pytest.approx((box["min"][1], box["min"][0]))
    assert patches[0].get_width() == pytest.approx(box["max"][1] - box["min"][1])
    assert patches[1].center == pytest.approx((cylinder["center"][1], cylinder["center"][0]))
    assert patches[1].radius == pytest.approx(cylinder["radius"])
    assert patches[2].center == pytest.approx((sphere["center"][1], sphere["center"][0]))


def test_tether_drawn_at_the_requested_instants_between_the_attach_points() -> None:
    plan = make_plan("curved")
    fig = plan_figure(plan, tether_instants=4)
    top, side = fig.axes[:2]
    top_cables, side_cables = _by_gid(top, "tether"), _by_gid(side, "tether")
    assert len(top_cables) == len(side_cables) == 4
    asv = np.array(plan["vehicles"]["asv"]["position"])
    auv = np.array(plan["vehicles"]["auv"]["position"])
    attach_asv = np.array(plan["tether"]["asv_attach"])
    attach_auv = np.array(plan["tether"]["auv_attach"])
    # The first instant is the plan's start, the last its end.
    for cable, i in ((top_cables[0], 0), (top_cables[-1], -1)):
        east, north = cable.get_xdata(), cable.get_ydata()
        assert (north[0], east[0]) == pytest.approx(tuple((asv[i] + attach_asv)[:2]))
        assert (north[-1], east[-1]) == pytest.approx(tuple((auv[i] + attach_auv)[:2]))
    for cable, i in ((side_cables[0], 0), (side_cables[-1], -1)):
        down = cable.get_ydata()
        assert down[0] == pytest.approx(asv[i, 2] + attach_asv[2])
        assert down[-1] == pytest.approx(auv[i, 2] + attach_auv[2])
        assert down.max() > max(down[0], down[-1]), "a slack tether sags below its ends"
    assert _by_gid(plan_figure(plan, tether_instants=0).axes[0], "tether") == []


def test_views_have_the_documented_axes() -> None:
    fig = plan_figure(make_plan("curved"))
    top, side = fig.axes[:2]
    assert top.get_aspect() == 1.0
    assert side.yaxis_inverted(), "depth grows downwards"
    assert "east" in top.get_xlabel() and "north" in top.get_ylabel()
    assert "depth" in side.get_ylabel()
    path = _by_gid(side, "path-auv")[0]
    assert path.get_ydata().max() == pytest.approx(7.0), "side view y is the AUV's down"


def test_title_names_the_scenario_and_key_metrics() -> None:
    plan = make_plan(scenario="bop_turbine")
    title = plan_figure(plan).get_suptitle()
    assert "bop_turbine" in title
    assert f"LASV {plan['metrics']['LASV']:.1f} m" in title
    assert f"AVGD {plan['metrics']['AVGD']:.2f} m" in title
    del plan["metrics"]
    assert "bop_turbine" in plan_figure(plan).get_suptitle()


def test_plotting_does_not_modify_the_plan(tmp_path: Path) -> None:
    plan = make_plan("curved", seabed_grid=True, hold_s=3.0)
    before = copy.deepcopy(plan)
    plot_plan(plan, tmp_path / "p.png")
    assert plan == before


@pytest.mark.parametrize(
    "mutate, field",
    [
        (lambda p: p.update(format="qgc"), "format"),
        (lambda p: p["bounds"].pop("north"), r"bounds\.north"),
        (lambda p: p["tether"].pop("length_m"), r"tether\.length_m"),
        (lambda p: p["obstacles"].append({"type": "cone"}), r"obstacles\[3\]"),
        (lambda p: p["vehicles"]["auv"]["position"].pop(), r"vehicles\.auv\.position"),
        (lambda p: p.update(seabed={"depth_m": -3.0}), "seabed"),
    ],
)
def test_bad_plan_names_the_field(tmp_path: Path, mutate, field: str) -> None:
    plan = make_plan()
    mutate(plan)
    with pytest.raises(PlanError, match=field):
        plot_plan(plan, tmp_path / "p.png")
    assert not (tmp_path / "p.png").exists()


def test_importing_coralguide_modules_does_not_import_matplotlib() -> None:
    code = "import sys, coralguide.plot, coralguide.export; print('matplotlib' in sys.modules)"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True)
    assert result.stdout.strip() == "False"
