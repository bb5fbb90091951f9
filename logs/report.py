"""The text of ``coralguide analyze``: one run in columns by source (ground truth,
estimate), or two runs side by side (``--compare``)."""

from __future__ import annotations

from typing import Any, Callable, Sequence

from coralguide.planfile import VEHICLES

_SOURCE_TITLES = {"truth": "ground truth", "estimate": "estimate"}
_AXES = ("north", "east", "down")
_TABLE1 = ("LASV", "LAUV", "NC", "NT", "AVGD", "STDS", "STDU", "STDT", "DOBS", "DURATION")

Row = tuple[str, list[Any]]


def _fmt(value: Any) -> str:
    if value is None:
        return "-"
    if isinstance(value, bool):
        return str(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return str(value)  # already rounded to its unit's resolution (mm to 0.1, m and s to 0.001)
    if isinstance(value, (list, tuple)):
        return " / ".join(_fmt(v) for v in value)
    return str(value)


def _table(title: str, columns: Sequence[str], rows: list[Row]) -> list[str]:
    width = max([len(label) for label, _ in rows] + [len(title)]) + 2
    cells = [[_fmt(v) for v in values] for _, values in rows]
    col_w = [max([len(c)] + [len(r[i]) for r in cells]) + 2 for i, c in enumerate(columns)]
    lines = [title.ljust(width) + "".join(c.rjust(w) for c, w in zip(columns, col_w))]
    for (label, _), row in zip(rows, cells):
        lines.append(("  " + label).ljust(width) + "".join(v.rjust(w) for v, w in zip(row, col_w)))
    return lines


def _get(d: Any, *path: Any) -> Any:
    for key in path:
        if d is None:
            return None
        if isinstance(key, int):
            d = d[key] if isinstance(d, list) and len(d) > key else None
        else:
            d = d.get(key) if isinstance(d, dict) else None
    return d


def _deviation_rows(get: Callable[..., list[Any]]) -> list[Row]:
    rows: list[Row] = []
    for v in VEHICLES:
        name = v.upper()
        for i, axis in enumerate(_AXES):
            rows.append((f"{name} {axis} mean / max", get("deviation", v, ("mean_abs_mm", i), ("max_abs_mm", i))))
        rows.append((f"{name} 3-D mean / max", get("deviation", v, "mean_3d_mm", "max_3d_mm")))
        rows.append((f"{name} along-track mean (+ ahead) / max |.|", get("deviation", v, "along_mean_mm", "along_max_abs_mm")))
        rows.append((f"{name} cross-track mean / max", get("deviation", v, "cross_mean_mm", "cross_max_mm")))
    return rows


def _arrival_rows(get: Callable[..., list[Any]]) -> list[Row]:
    return [
        ("waypoints both move into", get("arrivals", "summary", "both_moving")),
        ("waypoints with both arrivals", get("arrivals", "summary", "with_both")),
        ("mean skew", get("arrivals", "summary", "mean_skew_s")),
        ("mean |skew|", get("arrivals", "summary", "mean_abs_skew_s")),
        ("max |skew|", get("arrivals", "summary", "max_abs_skew_s")),
        ("ASV from its goal: at the end / closest [mm]", get("goals", "asv", "end_mm", "closest_mm")),
        ("AUV from its goal: at the end / closest [mm]", get("goals", "auv", "end_mm", "closest_mm")),
        ("ASV from its goal 5 s / 20 s after done, worst [mm]", get("holding", "asv", ("at_mm", "5"), ("at_mm", "20"), "max_mm")),
        ("AUV from its goal 5 s / 20 s after done, worst [mm]", get("holding", "auv", ("at_mm", "5"), ("at_mm", "20"), "max_mm")),
    ]


def _tether_rows(get: Callable[..., list[Any]]) -> list[Row]:
    return [
        ("distance mean / max [m]", get("tether", None, "distance_mean_m", "distance_max_m")),
        ("distance / length mean / max", get("tether", None, "ratio_mean", "ratio_max")),
        ("min slack [m]", get("tether", None, "slack_min_m")),
        ("time above 90 % of length [s]", get("tether", None, "time_above_90pct_s")),
        ("min clearance to obstacles: tether / ASV / AUV [m]", get("tether", None, "tether_obstacle_min_m", "asv_obstacle_min_m", "auv_obstacle_min_m")),
        ("min clearance to seabed: tether / ASV / AUV [m]", get("tether", None, "tether_seabed_min_m", "asv_seabed_min_m", "auv_seabed_min_m")),
    ]


def _getter(columns: list[dict[str, Any] | None]) -> Callable[..., list[Any]]:
    """get(section, vehicle_or_None, *fields): per column, one value or a tuple of several
    (a field may be (name, index) for a list element)."""

    def get(section: str, vehicle: str | None, *fields: Any) -> list[Any]:
        out = []
        for src in columns:
            base = _get(src, section, vehicle) if vehicle is not None else _get(src, section)
            values = [_get(base, *f) if isinstance(f, tuple) else _get(base, f) for f in fields]
            out.append(values[0] if len(values) == 1 else (None if all(x is None for x in values) else values))
        return out

    return get


def _header(summary: dict[str, Any]) -> list[str]:
    plans = summary["plans"]
    lines = [f"{summary['file']}: scenario {summary['scenario'] or '?'}, {len(plans)} plan(s), RFRQ {summary['replans']['RFRQ']}, "
             f"flown {summary['flown_s']:.1f} s of mission time (plan clock from the {summary['plan_clock']})"]  # fmt: skip
    platforms = summary.get("platforms")
    if platforms:
        surface = {"blueboat": "BlueBoat (ArduRover)", "bluerov2": "BlueROV2 held at the surface (ArduSub)"}.get(platforms["asv"], platforms["asv"])
        lines.append(f"surface role (ASV): {surface}; underwater role (AUV): BlueROV2 (ArduSub)")
    lines += [f"warning: {w}" for w in summary["warnings"]]
    return lines


def format_report(summary: dict[str, Any]) -> str:
    """The table of one run (deviation in mm, times in s)."""
    names = [n for n in ("truth", "estimate") if n in summary["sources"]]
    columns = [_SOURCE_TITLES[n] for n in names]
    srcs = [summary["sources"][n] for n in names]
    lines = _header(summary)
    if not srcs:
        return "\n".join(lines)
    get = _getter(srcs)
    lines += [""] + _table("Deviation from the plan [mm]", columns, [(label, vals) for label, vals in _deviation_rows(lambda s, v, *f: get(s, v, *f))])
    evt = summary.get("estimate_vs_truth")
    if evt:
        rows = [(f"{v.upper()} {axis}", [_get(evt, v, "mean_abs_mm", i), _get(evt, v, "max_abs_mm", i)]) for v in VEHICLES for i, axis in enumerate(_AXES)]
        rows += [(f"{v.upper()} 3-D", [_get(evt, v, "mean_3d_mm"), _get(evt, v, "max_3d_mm")]) for v in VEHICLES]
        rows = [(label, vals + [_get(evt, label.split()[0].lower(), "at_start_mm", _AXES.index(label.split()[1]))
                                if label.split()[1] in _AXES else None]) for label, vals in rows]
        lines += [""] + _table("Estimate - ground truth while the plan flew [mm]", ["mean", "max", "at start"], rows)
    lines += [""] + _table("Arrival skew ASV - AUV at synchronized waypoints [s]", columns, _arrival_rows(lambda s, a, *f: get(s, a, *f)))
    lines += [""] + _table("Tether and clearance", columns, _tether_rows(get))
    table1 = [(key, [summary["planned_table1"].get(key)] + [_get(s, "table1", key) for s in srcs]) for key in _TABLE1]
    lines += [""] + _table("Table I (planned, and as flown)", ["planned"] + columns, table1)
    lines += ["", f"Replans (RFRQ): {summary['replans']['RFRQ']}"]
    lines += [f"  at {e['log_time_s']:.3f}: {e['text']}" for e in summary["replans"]["events"]]
    contacts = summary.get("contacts") or {}
    if contacts.get("before_arming") or contacts.get("in_flight"):
        lines += ["", f"Simulator contact reports: {len(contacts['in_flight'])} in flight, {len(contacts['before_arming'])} before arming"]
        lines += [f"  {phase.replace('_', ' ')} {c['vehicle']}: {c['text']}" for phase in ("in_flight", "before_arming") for c in contacts[phase]]
    return "\n".join(lines)


def _primary(summary: dict[str, Any]) -> tuple[str, dict[str, Any] | None]:
    for name in ("truth", "estimate"):
        if name in summary["sources"]:
            return name, summary["sources"][name]
    return "none", None


def format_compare(a: dict[str, Any], b: dict[str, Any]) -> str:
    """Two runs side by side, each judged by ground truth when it has it, else its estimate."""
    (na, sa), (nb, sb) = _primary(a), _primary(b)
    columns = [f"A ({_SOURCE_TITLES.get(na, na)})", f"B ({_SOURCE_TITLES.get(nb, nb)})"]
    lines = ["A: " + _header(a)[0], "B: " + _header(b)[0]] + [f"warning: {w}" for w in a["warnings"] + b["warnings"]]
    get = _getter([sa, sb])
    lines += [""] + _table("Deviation from the plan [mm]", columns, _deviation_rows(get))
    lines += [""] + _table("Arrival skew ASV - AUV [s]", columns, _arrival_rows(get))
    lines += [""] + _table("Tether and clearance", columns, _tether_rows(get))
    lines += [""] + _table("Table I as flown", columns, [(k, [_get(sa, "table1", k), _get(sb, "table1", k)]) for k in _TABLE1])
    lines += [""] + _table("Replans", columns, [("RFRQ", [a["replans"]["RFRQ"], b["replans"]["RFRQ"]])])
    return "\n".join(lines)
