"""Pictures of a run (PNG, matplotlib's object-oriented API on the Agg canvas):

- ``paths.png``: the plan's top and side views (``coralguide.plot.plan_figure``: bounds,
  obstacles, seabed, planned paths and tether) with the flown paths and the flown
  tether at a few instants drawn over them;
- ``deviation.png``: each vehicle's deviation from the plan (north, east, down) over
  mission time;
- ``tether.png``: the distance between the attachment points over the tether's length,
  and the tether's clearance from obstacles and seabed, over mission time.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from coralguide.planfile import VEHICLES
from coralguide.tether import catenary_points
from logs.analysis import Analysis, SourceResult

_COLORS = {"asv": "tab:blue", "auv": "tab:orange"}
_FLOWN = {"asv": "navy", "auv": "saddlebrown"}
_STYLE = {"truth": "-", "estimate": ":"}
_TITLE = {"truth": "ground truth", "estimate": "estimate"}
_AXES = ("north", "east", "down")


def _primary(analysis: Analysis) -> SourceResult | None:
    return analysis.sources.get("truth") or analysis.sources.get("estimate")


def _section(plan_positions: dict[str, np.ndarray], first: str) -> tuple[np.ndarray, np.ndarray]:
    """The side view's plane as coralguide.plot draws it: along the first vehicle's start-to-goal bearing."""
    for v in [first] + [x for x in VEHICLES if x != first]:
        p = plan_positions[v]
        delta = p[-1, :2] - p[0, :2]
        if np.hypot(*delta) > 1e-6:
            return p[0, :2], delta / np.hypot(*delta)
    return plan_positions[first][0, :2], np.array([1.0, 0.0])


def paths_figure(analysis: Analysis):
    from coralguide.plot import plan_figure

    plan = analysis.run.plans[min(analysis.run.plans)]
    fig = plan_figure(plan.raw, tether_instants=0)
    top, side = fig.axes[0], fig.axes[1]
    origin_ne, direction = _section(plan.position, plan.first_vehicle)

    def x(points: np.ndarray) -> np.ndarray:
        return (points[..., :2] - origin_ne) @ direction

    for pid in sorted(analysis.run.plans)[1:]:
        later = analysis.run.plans[pid]
        for v in VEHICLES:
            p = later.position[v]
            label = f"{v.upper()} plan {pid} (replan)"
            top.plot(p[:, 1], p[:, 0], color=_COLORS[v], linestyle="--", linewidth=1.2, alpha=0.8, label=label)
            side.plot(x(p), p[:, 2], color=_COLORS[v], linestyle="--", linewidth=1.2, alpha=0.8)
    for name, src in analysis.sources.items():
        for v, s in src.samples.items():
            label = f"{v.upper()} flown ({_TITLE[name]})"
            top.plot(s.position_ned[:, 1], s.position_ned[:, 0], color=_FLOWN[v], linestyle=_STYLE[name], linewidth=1.3, label=label)
            side.plot(x(s.position_ned), s.position_ned[:, 2], color=_FLOWN[v], linestyle=_STYLE[name], linewidth=1.3)
    src = _primary(analysis)
    if src is not None and src.grid is not None:
        grid = src.grid
        for k, i in enumerate(np.unique(np.linspace(0, len(grid.mission_s) - 1, 5).round().astype(int))):
            p = analysis.run.plans.get(int(grid.plan_id[i]), plan)
            cable = catenary_points(grid.position["asv"][i] + p.asv_attach_ned, grid.position["auv"][i] + p.auv_attach_ned, p.tether_length_m, 40)
            label = f"flown tether ({_TITLE[src.name]})" if k == 0 else None
            top.plot(cable[:, 1], cable[:, 0], color="seagreen", linewidth=1.0, alpha=0.8, label=label)
            side.plot(x(cable), cable[:, 2], color="seagreen", linewidth=1.0, alpha=0.8)
    for legend in list(fig.legends):
        legend.remove()
    handles, labels = {}, []
    for ax in (top, side):
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if lab not in handles:
                handles[lab] = h
                labels.append(lab)
    fig.legend([handles[lab] for lab in labels], labels, loc="outside lower center", ncol=min(6, len(labels)), fontsize="small")
    fig.suptitle(f"{analysis.run.source}: planned (solid colour) and flown", fontsize="medium")
    return fig


def deviation_figure(analysis: Analysis):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 6.5), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, 1, sharex=True)
    colors = {"north": "tab:red", "east": "tab:green", "down": "tab:purple"}
    for ax, v in zip(axes, VEHICLES):
        for name, src in analysis.sources.items():
            s = src.samples.get(v)
            if s is None or not len(s.mission_s):
                continue
            dev = 1000.0 * s.deviation_ned
            for a, axis in enumerate(_AXES):
                ax.plot(s.mission_s, dev[:, a], color=colors[axis], linestyle=_STYLE[name], linewidth=1.0, label=f"{axis} ({_TITLE[name]})")
        ax.axhline(0.0, color="0.4", linewidth=0.8)
        ax.set_ylabel(f"{v.upper()} deviation [mm]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="x-small", ncol=3, loc="upper right")
    axes[-1].set_xlabel("mission time [s] (vehicle clock)")
    fig.suptitle("Deviation from the plan at the executor's plan clock (flown - planned, plan frame NED)", fontsize="medium")
    return fig


def tether_figure(analysis: Analysis):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 6.5), layout="constrained")
    FigureCanvasAgg(fig)
    ratio_ax, clear_ax = fig.subplots(2, 1, sharex=True)
    for name, src in analysis.sources.items():
        if src.grid is None or src.tether is None:
            continue
        t = src.grid.mission_s
        ratio_ax.plot(t, src.tether.ratio, color="seagreen", linestyle=_STYLE[name], label=f"distance / length ({_TITLE[name]})")
        if np.isfinite(src.tether.tether_obstacle_m).any():
            clear_ax.plot(t, src.tether.tether_obstacle_m, color="0.3", linestyle=_STYLE[name], label=f"tether to obstacles ({_TITLE[name]})")
        clear_ax.plot(t, src.tether.tether_seabed_m, color="peru", linestyle=_STYLE[name], label=f"tether to seabed ({_TITLE[name]})")
    ratio_ax.axhline(0.9, color="darkorange", linestyle="--", linewidth=1.0, label="90 %")
    ratio_ax.axhline(1.0, color="red", linestyle="--", linewidth=1.0, label="taut")
    ratio_ax.set_ylabel("attachment distance / tether length")
    clear_ax.axhline(0.0, color="red", linewidth=0.8)
    clear_ax.set_ylabel("clearance [m]")
    clear_ax.set_xlabel("mission time [s] (vehicle clock)")
    for ax in (ratio_ax, clear_ax):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="x-small", loc="lower right")
    fig.suptitle("Tether over the run", fontsize="medium")
    return fig


def write_plots(analysis: Analysis, directory: str | Path, *, dpi: int = 100) -> list[Path]:
    """Write paths.png, deviation.png and tether.png into ``directory`` (created); returns their paths."""
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name, make in (("paths.png", paths_figure), ("deviation.png", deviation_figure), ("tether.png", tether_figure)):
        path = out / name
        make(analysis).savefig(path, dpi=dpi)
        written.append(path)
    return written
