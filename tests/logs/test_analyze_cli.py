"""`coralguide analyze` from the command line: .mcap and .tlog, --json, --plot,
--compare, and files that are cut short, damaged or not logs at all."""

from __future__ import annotations

import json

import numpy as np
import pytest
from run_samples import SYSID, FlightModel, write_run, write_tlog

from coralguide.cli import main
from coralguide.planfile import save_plan


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli")
    model = FlightModel(speedup=1.0)  # a .tlog has only the wall clock: a simulator at real time
    write_run(d / "run.mcap", model, recorder_kwargs={"chunk_size": 16_000})  # chunks spread over the run, as in a real-time one
    write_tlog(d / "flight.tlog", model)
    save_plan(model.plan, d / "plan.json")
    return d, model


def _run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    assert "Traceback" not in out + err
    return code, out, err


def test_table_and_plots(logs, capsys, tmp_path) -> None:
    d, _ = logs
    code, out, _ = _run(capsys, "analyze", str(d / "run.mcap"), "--plot", str(tmp_path / "plots"))
    assert code == 0
    for heading in ("Deviation from the plan [mm]", "ground truth", "estimate", "Estimate - ground truth", "Arrival skew",
                    "time above 90 % of length", "Table I (planned, and as flown)", "Replans (RFRQ): 0"):
        assert heading in out
    for name in ("paths.png", "deviation.png", "tether.png"):
        data = (tmp_path / "plots" / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000
        assert f"plot written to {tmp_path / 'plots' / name}" in out


def test_json_is_the_same_numbers(logs, capsys) -> None:
    d, _ = logs
    code, out, _ = _run(capsys, "analyze", str(d / "run.mcap"), "--json")
    assert code == 0
    data = json.loads(out)
    asv = data["sources"]["truth"]["deviation"]["asv"]
    code, text, _ = _run(capsys, "analyze", str(d / "run.mcap"))
    assert f"{asv['mean_abs_mm'][0]} / {asv['max_abs_mm'][0]}" in text
    assert data["replans"]["RFRQ"] == 0 and data["plan_clock"] == "state stream"


def test_tlog_with_its_plan_matches_the_run_log(logs, capsys) -> None:
    d, model = logs
    start_s = float(model.log_ns(model.run0_s)) / 1e9
    code, out, err = _run(capsys, "analyze", str(d / "flight.tlog"), "--plan", str(d / "plan.json"), "--plan-start", f"{start_s:.6f}", "--json")
    assert code == 0, err
    tlog = json.loads(out)
    _, out, _ = _run(capsys, "analyze", str(d / "run.mcap"), "--json")
    mcap = json.loads(out)
    assert tlog["kind"] == "tlog" and set(tlog["sources"]) == {"truth", "estimate"}
    for v in ("asv", "auv"):
        a, b = tlog["sources"]["truth"]["deviation"][v], mcap["sources"]["truth"]["deviation"][v]
        np.testing.assert_allclose(a["mean_abs_mm"], b["mean_abs_mm"], atol=3.0)
    # Without --plan-start, the start is found from the motion.
    code, out, _ = _run(capsys, "analyze", str(d / "flight.tlog"), "--plan", str(d / "plan.json"), "--json")
    found = json.loads(out)
    assert code == 0 and found["plan_clock"].startswith("motion")
    # The ASV, offset to the side of its path, reaches the threshold speed ~0.2 s early.
    assert found["plan_start_unix_s"] == pytest.approx(start_s, abs=0.3)


def test_tlog_system_ids_can_be_mapped(logs, capsys, tmp_path) -> None:
    d, model = logs
    path = tmp_path / "ids.tlog"
    write_tlog(path, model, sysids={"asv": 7, "auv": SYSID["auv"]})
    code, out, _ = _run(capsys, "analyze", str(path), "--plan", str(d / "plan.json"))
    assert code == 0 and "no position of the ASV (system id 2)" in out and "7 (" in out
    code, out, _ = _run(capsys, "analyze", str(path), "--plan", str(d / "plan.json"), "--asv-sysid", "7", "--json")
    assert code == 0 and json.loads(out)["sources"]["truth"]["deviation"]["asv"] is not None


def test_compare_two_runs(logs, capsys, tmp_path) -> None:
    d, _ = logs
    other = tmp_path / "other.mcap"
    write_run(other, FlightModel(speedup=1.0, auv_lag_s=1.0))
    code, out, _ = _run(capsys, "analyze", str(d / "run.mcap"), "--compare", str(other))
    assert code == 0 and "A (ground truth)" in out and "B (ground truth)" in out
    code, out, _ = _run(capsys, "analyze", str(d / "run.mcap"), "--compare", str(other), "--json")
    data = json.loads(out)
    assert data["b"]["sources"]["truth"]["arrivals"]["summary"]["mean_skew_s"] == pytest.approx(-1.0, abs=0.05)
    assert data["a"]["sources"]["truth"]["arrivals"]["summary"]["mean_skew_s"] == pytest.approx(-0.5, abs=0.05)


def test_a_truncated_log_is_analysed_with_a_warning(logs, capsys, tmp_path) -> None:
    d, _ = logs
    whole = (d / "run.mcap").read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(whole[: len(whole) * 2 // 3])
    code, out, _ = _run(capsys, "analyze", str(cut))
    assert code == 0 and "warning:" in out and "cut short" in out and str(cut) in out
    code, out, _ = _run(capsys, "analyze", str(cut), "--json")
    data = json.loads(out)
    assert 0 < data["flown_s"] < json.loads(_run(capsys, "analyze", str(d / "run.mcap"), "--json")[1])["flown_s"]


@pytest.mark.parametrize(
    ("content", "expect"),
    [
        (b"", "neither an MCAP run log nor a MAVLink .tlog"),
        (b'{"format": "coralguide-plan"}', "neither an MCAP run log nor a MAVLink .tlog"),
        (b"\x89MCAP0\r\n", "holds no messages"),
        (b"\x89MCAP0\r\n" + bytes(range(256)) * 40, "holds no messages (the file is cut short"),
    ],
)
def test_foreign_and_empty_files_are_clear_errors(content, expect, capsys, tmp_path) -> None:
    path = tmp_path / "bad.mcap"
    path.write_bytes(content)
    code, out, err = _run(capsys, "analyze", str(path))
    assert code == 2 and str(path) in err and expect in err


def test_a_damaged_chunk_is_skipped_with_a_warning(logs, capsys, tmp_path) -> None:
    from mcap.reader import make_reader

    d, _ = logs
    with open(d / "run.mcap", "rb") as f:
        summary = make_reader(f).get_summary()
    state_id = next(c.id for c in summary.channels.values() if c.topic == "/mission/state")
    chunk = [c for c in summary.chunk_indexes if state_id in c.message_index_offsets][2]
    data = bytearray((d / "run.mcap").read_bytes())
    middle = chunk.chunk_start_offset + chunk.chunk_length // 2
    data[middle : middle + 64] = bytes(64)  # zeros inside the compressed data of a state chunk
    path = tmp_path / "damaged.mcap"
    path.write_bytes(bytes(data))
    code, out, _ = _run(capsys, "analyze", str(path))
    assert code == 0 and "warning:" in out and "damaged" in out and str(path) in out


def _frame_start_after(tlog: bytes, offset: int) -> int:
    """Where the first tlog record (8-byte time, then one MAVLink frame) at or after ``offset`` begins."""
    at = 0
    while at < offset:
        length, signed = tlog[at + 9], tlog[at + 8] == 0xFD and tlog[at + 10] & 0x01
        at += 8 + (12 + length + (13 if signed else 0) if tlog[at + 8] == 0xFD else 8 + length)
    return at


def test_tlog_errors(logs, capsys, tmp_path) -> None:
    d, _ = logs
    code, _, err = _run(capsys, "analyze", str(d / "flight.tlog"))
    assert code == 2 and "--plan" in err
    junk = tmp_path / "junk.tlog"
    junk.write_bytes(b"\x00" * 100)
    code, _, err = _run(capsys, "analyze", str(junk), "--plan", str(d / "plan.json"))
    assert code == 2 and "not a MAVLink telemetry log" in err
    whole = (d / "flight.tlog").read_bytes()
    cut = tmp_path / "cut.tlog"
    cut.write_bytes(whole[: _frame_start_after(whole, len(whole) // 2) + 8 + 5])  # 5 bytes into a frame
    code, out, _ = _run(capsys, "analyze", str(cut), "--plan", str(d / "plan.json"), "--plan-start", "1765780001")
    assert code == 0 and "cut short" in out
    code, _, err = _run(capsys, "analyze", str(d / "run.mcap"), "--plan", str(tmp_path / "missing.json"))
    assert code == 2 and "missing.json" in err
