"""The simulator's contact reports in a run log, split where the executor began arming."""

from __future__ import annotations

from pathlib import Path

from run_samples import planned

from logs.contacts import contact_reports
from logs.recorder import RunRecorder
from logs.rundata import load_mcap

T0_NS = 1_800_000_000 * 10**9


def _write(path: Path, events: list[tuple[float, str, str | None, str]]) -> None:
    with RunRecorder.open(path, {"scenario": "open", "plan_source": "synthetic"}) as rec:
        rec.write_plan(planned(), T0_NS, plan_id=0)
        for t_s, kind, vehicle, text in events:
            log_ns = T0_NS + int(t_s * 1e9)
            rec.write_event({"log_time_s": log_ns / 1e9, "vehicle_time_s": None, "kind": kind, "level": "info",
                             "vehicle": vehicle, "text": text, "data": {}}, log_ns)


def test_contacts_before_arming_are_kept_apart_from_the_missions_and_the_tethers_counted_once(tmp_path) -> None:
    _write(tmp_path / "run.mcap", [
        (1.0, "state", None, "preflight: checking both vehicles"),
        (2.0, "statustext", "asv", "ASV hit obstacle N-1.3 E-1.0 D0.0"),  # drifting while it boots
        (3.0, "statustext", "auv", "EKF3 IMU0 is using GPS"),
        (4.0, "state", None, "arming: GUIDED and arming both vehicles"),
        (5.0, "statustext", "auv", "Tether snag N1.0 E2.0 D3.0"),
        (5.001, "statustext", "asv", "Tether snag N1.0 E2.0 D3.0"),  # the same snag, over the boat's link
        (6.0, "statustext", "auv", "AUV touched seabed N1.0 E2.0 D9.0"),
        (7.0, "state", None, "arming: GUIDED and arming both vehicles"),  # a second arming (a resume) changes nothing
        (8.0, "statustext", "auv", "Tether touching seabed"),
        (8.002, "statustext", "asv", "Tether touching seabed"),
        (20.0, "statustext", "asv", "Tether touching seabed"),  # later: another contact
    ])
    got = contact_reports(load_mcap(tmp_path / "run.mcap"))
    assert [c["text"] for c in got["before_arming"]] == ["ASV hit obstacle N-1.3 E-1.0 D0.0"]
    assert [c["text"] for c in got["in_flight"]] == ["Tether snag N1.0 E2.0 D3.0", "AUV touched seabed N1.0 E2.0 D9.0",
                                                     "Tether touching seabed", "Tether touching seabed"]
    assert got["before_arming"][0]["vehicle"] == "asv"


def test_a_log_that_never_reached_arming_has_every_contact_before_it(tmp_path) -> None:
    _write(tmp_path / "run.mcap", [(1.0, "state", None, "preflight: checking both vehicles"),
                                   (2.0, "statustext", "asv", "ASV hit obstacle N0.0 E0.0 D0.0")])
    got = contact_reports(load_mcap(tmp_path / "run.mcap"))
    assert len(got["before_arming"]) == 1 and got["in_flight"] == []


def test_a_log_without_executor_states_counts_every_contact_as_in_flight(tmp_path) -> None:
    _write(tmp_path / "run.mcap", [(2.0, "statustext", "asv", "ASV hit obstacle N0.0 E0.0 D0.0")])
    got = contact_reports(load_mcap(tmp_path / "run.mcap"))
    assert got["before_arming"] == [] and len(got["in_flight"]) == 1
