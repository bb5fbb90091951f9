"""The sweep's table and summary: rows survive the CSV typed, the figures are the rows' own."""

import numpy as np
from hypothesis import given, settings, strategies as st

from mission.sweep.spec import SweepOptions, draw_run
from mission.sweep.flight import base_row, contacts_in_flight, run_passed, run_safe
from mission.sweep.summary import format_summary, summarise, worst_deviation_mm
from mission.sweep.table import COLUMN_TYPES, COLUMNS, RunTable, read_rows, write_rows

OPTIONS = SweepOptions(scenarios=("open", "bop"), runs=40, seed0=7)


def _row(i: int, rng: np.random.Generator) -> dict:
    row = base_row(draw_run(OPTIONS, i))
    outcome = ["completed"] * 6 + ["held", "timeout", "plan-failed"]
    row["outcome"] = outcome[int(rng.integers(len(outcome)))]
    if row["outcome"] == "plan-failed":
        row["reason"] = "no path, try another seed"
        return row
    row.update(collisions=int(rng.integers(2) * rng.integers(3)), seabed_contacts=int(rng.random() < 0.1), tether_snags=int(rng.random() < 0.1),
               tether_ratio_max=float(rng.uniform(0.5, 1.05)), replans=int(rng.integers(3)), wall_s=float(rng.uniform(5, 30)),
               skew_max_abs_s=float(rng.uniform(0, 3)), skew_mean_abs_s=float(rng.uniform(0, 1)), reason="a, \"quoted\"\nreason")
    for v in ("asv", "auv"):
        for a in "ned":
            row[f"{v}_mean_abs_{a}_mm"] = float(rng.uniform(0, 300))
            row[f"{v}_max_abs_{a}_mm"] = float(rng.uniform(300, 1500))
    total = row["collisions"] + row["seabed_contacts"] + row["tether_snags"]
    row["contacts_before_arming"] = int(rng.integers(total + 1))  # some of them while drifting at boot
    row["passed"] = row["outcome"] == "completed" and total == row["contacts_before_arming"] and row["tether_ratio_max"] <= 1.0
    return row


def _rows(n=40, seed=3):
    rng = np.random.default_rng(seed)
    return [_row(i, rng) for i in range(n)]


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 10_000))
def test_rows_read_back_as_written(tmp_path_factory, seed):
    rows = _rows(12, seed)
    path = tmp_path_factory.mktemp("table") / "runs.csv"
    write_rows(path, rows)
    back = read_rows(path)
    assert len(back) == len(rows)
    for wrote, read in zip(rows, back):
        for column in COLUMNS:
            value = wrote.get(column)
            if column == "reason":
                assert read[column] == value.replace("\n", " | ")
            elif value is None or value == "":
                assert read[column] in (None, "")
            else:
                assert read[column] == value and type(read[column]) is COLUMN_TYPES[column], column


def test_a_resumed_table_appends_under_one_header(tmp_path):
    rows = _rows(6)
    path = tmp_path / "runs.csv"
    with RunTable(path) as table:
        for row in rows[:4]:
            table.append(row)
    with RunTable(path) as table:
        for row in rows[4:]:
            table.append(row)
    assert [r["run"] for r in read_rows(path)] == [r["run"] for r in rows]
    assert path.read_text().count("run,seed,scenario") == 1


def test_the_summary_counts_and_percentiles_are_the_rows():
    rows = _rows()
    s = summarise(rows, worst=3)
    completed = [r for r in rows if r["outcome"] == "completed"]
    flown = [r for r in rows if r["outcome"] != "plan-failed"]
    assert s["runs"] == 40 and s["flown"] == len(flown) and s["completed"] == len(completed)
    assert s["completion_rate"] == round(len(completed) / len(flown), 4)
    assert s["passed"] == sum(r["passed"] for r in rows)
    assert s["collisions"]["total"] == sum(r.get("collisions", 0) + r.get("seabed_contacts", 0) for r in flown)
    assert s["collisions"]["runs"] == sum(1 for r in flown if r["collisions"] or r["seabed_contacts"])
    assert s["tether"]["violations"] == sum(1 for r in flown if r["tether_ratio_max"] > 1.0)
    assert s["tether"]["snags"] == sum(r["tether_snags"] for r in flown)
    in_flight = [r["collisions"] + r["seabed_contacts"] + r["tether_snags"] - r["contacts_before_arming"] for r in flown]
    assert s["contacts"]["in_flight"] == sum(in_flight) and s["contacts"]["in_flight_runs"] == sum(1 for c in in_flight if c)
    assert s["contacts"]["before_arming"] == sum(r["contacts_before_arming"] for r in flown)
    assert s["contacts"]["before_arming_runs"] == sum(1 for r in flown if r["contacts_before_arming"])
    assert any(r["passed"] and r["contacts_before_arming"] for r in rows), "the rows try a run that touched only before arming"
    assert s["replans"]["total"] == sum(r["replans"] for r in flown)
    for v in ("asv", "auv"):
        for a in "ned":
            values = [r[f"{v}_max_abs_{a}_mm"] for r in completed]
            p = s["deviation_of_completed_runs"][v][a]["max_abs_mm"]
            assert p["runs"] == len(completed)
            assert p["p50"] == round(float(np.percentile(values, 50)), 3) and p["max"] == round(max(values), 3)
            assert p["p50"] <= p["p90"] <= p["p95"] <= p["p99"] <= p["max"]
    assert s["arrival_skew_s"]["max_abs"]["max"] == round(max(r["skew_max_abs_s"] for r in completed), 3)


def test_the_worst_runs_are_the_failures_then_the_largest_deviations():
    rows = _rows()
    worst = summarise(rows, worst=3)["worst"]
    failing = [r["run"] for r in rows if not r["passed"] and r["outcome"] != "plan-failed"][:3]
    passing = sorted((r for r in rows if r["passed"]), key=lambda r: -worst_deviation_mm(r))[:3]
    assert [w["run"] for w in worst] == failing + [r["run"] for r in passing]
    assert all(w["replay"].startswith(f"coralguide demo {w['scenario']} --seed {w['seed']} ") for w in worst)
    text = format_summary(summarise(rows, worst=3))
    assert all(w["replay"] in text for w in worst)


def test_a_run_passes_on_what_it_touched_from_arming_on():
    row = {"outcome": "completed", "collisions": 1, "seabed_contacts": 0, "tether_snags": 1, "tether_ratio_max": 0.9}
    assert not run_passed({**row, "contacts_before_arming": 0})
    assert not run_passed({**row, "contacts_before_arming": 1})  # one of the two came in flight
    assert run_passed({**row, "contacts_before_arming": 2})  # both while drifting at boot
    assert contacts_in_flight({**row, "contacts_before_arming": 1}) == 1
    assert not run_passed({**row, "contacts_before_arming": 2, "tether_ratio_max": 1.01})
    assert not run_passed({**row, "contacts_before_arming": 2, "outcome": "held"}), "a kind world: nothing should hold"
    sea = {**row, "contacts_before_arming": 2, "estimation_error": "realistic", "sea_state": 3.0}
    assert run_passed({**sea, "outcome": "held"}) and run_passed({**sea, "outcome": "refused"}), "the safe thing at sea"
    assert run_passed({**row, "contacts_before_arming": 2, "outcome": "held", "fault": "leak (auv:leak) at 40% of the plan"})
    assert not run_passed({**sea, "outcome": "held", "contacts_before_arming": 1}), "held, but it touched something"
    assert not run_passed({**sea, "outcome": "aborted"})
    assert not run_passed({**row, "collisions": None, "contacts_before_arming": 0})  # no counts: not a pass
    declined = {"outcome": "plan-failed", "reason": "no plan exists with the uncertainty budget ...", "collisions": None,
                "seabed_contacts": None, "tether_snags": None, "tether_ratio_max": None}
    assert run_safe(declined) and not run_passed(declined), "the planner declined: nothing started, nothing done"


def test_the_summary_says_how_often_the_uncertainty_budget_held_by_the_truth():
    rows = _rows()
    assert summarise(rows)["budget"] is None  # no run flew with a budget
    flown = [r for r in rows if r["outcome"] != "plan-failed"]
    for i, r in enumerate(flown):
        r["budget"] = "asv 0.70 m, auv 0.34 m (1-sigma), k=2"
        r["budget_held"] = None if i % 5 == 0 else i % 3 != 0  # None: no truth to judge it by
    judged = [r["budget_held"] for r in flown if r["budget_held"] is not None]
    s = summarise(rows)
    assert s["budget"] == {"runs": len(judged), "held": sum(judged), "share": round(sum(judged) / len(judged), 4)}
    assert 0 < s["budget"]["held"] < s["budget"]["runs"]
    assert f"uncertainty budget held (each vehicle within k sigma of its belief while the plan flew, by the truth): {sum(judged)} of {len(judged)} runs" in format_summary(s)
