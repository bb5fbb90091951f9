"""The recorder through its public API, read back with the mcap package's own reader."""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path

import numpy as np
import pymap3d
import pytest
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.Log_pb2 import Log
from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from mcap.reader import make_reader
from pymavlink.dialects.v20 import ardupilotmega as mavlink2
from run_samples import SYSID, FlightModel, planned, write_run

from logs.recorder import RecorderError, RunRecorder
from logs.reader import LogReader

T0 = 1_765_780_000_000_000_000


@pytest.fixture(scope="module")
def run_file(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, FlightModel, dict]:
    path = tmp_path_factory.mktemp("rec") / "run.mcap"
    model = FlightModel(replan_at_s=20.0)
    counts = write_run(path, model)
    return path, model, counts


def _messages(path: Path, topics=None):
    with open(path, "rb") as f:
        reader = make_reader(f)
        return [(s, c, m) for s, c, m in reader.iter_messages(topics=topics)]


def test_the_mcap_reader_sees_every_topic_with_its_schema(run_file) -> None:
    path, model, counts = run_file
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        by_topic = {c.topic: c for c in summary.channels.values()}
        n = {c.topic: summary.statistics.channel_message_counts[c.id] for c in summary.channels.values()}
        chunks = summary.chunk_indexes
    assert {c.compression for c in chunks} == {"zstd"}
    assert n["/mission/state"] == counts["state"]
    assert n["/plan"] == 2
    frames = sum(n[f"/mavlink/{v}/{d}"] for v in SYSID for d in ("rx", "tx") if f"/mavlink/{v}/{d}" in n)
    assert frames == counts["mavlink"]
    assert n["/mavlink/auv/rx/SIM_STATE"] == n["/mavlink/asv/rx/SIM_STATE"] == len(model.truth_times())
    assert by_topic["/mavlink/auv/rx"].message_encoding == "mavlink" and by_topic["/mavlink/auv/rx"].schema_id == 0
    schemas = summary.schemas
    for topic, name in (("/auv/pose", "foxglove.PoseInFrame"), ("/tf", "foxglove.FrameTransforms"), ("/scene/tether", "foxglove.SceneUpdate"),
                        ("/mission/log", "foxglove.Log"), ("/asv/location", "foxglove.LocationFix"), ("/auv/truth/pose", "foxglove.PoseInFrame")):
        ch = by_topic[topic]
        assert ch.message_encoding == "protobuf" and schemas[ch.schema_id].name == name and schemas[ch.schema_id].encoding == "protobuf"
    for topic in ("/mission/state", "/mission/events", "/plan", "/mavlink/asv/rx/SIM_STATE", "/mavlink/auv/tx/SET_POSITION_TARGET_LOCAL_NED"):
        ch = by_topic[topic]
        assert ch.message_encoding == "json" and schemas[ch.schema_id].encoding == "jsonschema"
        json.loads(schemas[ch.schema_id].data)


def test_raw_frames_are_byte_exact_and_decoded_beside_them(run_file) -> None:
    path, model, _ = run_file
    raw = [m for _, _, m in _messages(path, ["/mavlink/auv/rx"])]
    decoded = [(m, json.loads(m.data)) for _, _, m in _messages(path, ["/mavlink/auv/rx/SIM_STATE"])]
    parser = mavlink2.MAVLink(None)
    sim = [parser.decode(bytearray(m.data)) for m in raw]
    sim = [(m, s) for m, s in zip(raw, sim) if s.get_type() == "SIM_STATE"]
    assert len(sim) == len(decoded)
    for (raw_msg, frame), (dec_msg, fields) in zip(sim, decoded):
        assert raw_msg.log_time == dec_msg.log_time
        assert fields["mavpackettype"] == "SIM_STATE" and fields["_sysid"] == SYSID["auv"]
        assert fields["lat_int"] == frame.lat_int and fields["vn"] == pytest.approx(frame.vn)
    # The sender's clock is the publish time where the message has one.
    att = [(m, json.loads(m.data)) for _, _, m in _messages(path, ["/mavlink/asv/rx/GLOBAL_POSITION_INT"])]
    assert all(m.publish_time == f["time_boot_ms"] * 1_000_000 for m, f in att)
    tx = [m for _, _, m in _messages(path, ["/mavlink/asv/tx"])]
    assert tx and mavlink2.MAVLink(None).decode(bytearray(tx[0].data)).get_type() == "SET_POSITION_TARGET_LOCAL_NED"


def test_state_plan_and_events_round_trip_and_drive_the_3d_scene(run_file) -> None:
    path, model, _ = run_file
    states = [(m, json.loads(m.data)) for _, _, m in _messages(path, ["/mission/state"])]
    assert [s["plan_id"] for _, s in states].count(1) > 0 and states[0][1]["future_key"] == {"tolerated": True}
    assert all(m.publish_time == round(s["vehicle_time_s"] * 1e9) for m, s in states[:50])
    plans = [json.loads(m.data) for _, _, m in _messages(path, ["/plan"])]
    assert [p["plan_id"] for p in plans] == [0, 1] and plans[1]["plan"]["t"][0] == 0
    poses = [PoseInFrame.FromString(m.data) for _, _, m in _messages(path, ["/auv/pose"])]
    assert len(poses) == len(states)
    for pose, (_, s) in zip(poses[::40], states[::40]):
        est = s["vehicles"]["auv"]["estimate"]["position_ned"]
        assert pose.frame_id == "plan_ned"
        assert [pose.pose.position.x, pose.pose.position.y, pose.pose.position.z] == pytest.approx(est)
    tf = FrameTransforms.FromString(_messages(path, ["/tf"])[0][2].data)
    assert {(t.parent_frame_id, t.child_frame_id) for t in tf.transforms} == {("world", "plan_ned"), ("plan_ned", "asv"), ("plan_ned", "auv")}
    tether = SceneUpdate.FromString(_messages(path, ["/scene/tether"])[0][2].data)
    assert len(tether.entities[0].lines[0].points) == 8
    world = SceneUpdate.FromString(_messages(path, ["/scene/world"])[0][2].data)
    assert sum(len(e.cubes) + len(e.cylinders) + len(e.spheres) for e in world.entities if e.id == "world/obstacles") == len(model.plan["obstacles"])
    logs = [Log.FromString(m.data) for _, _, m in _messages(path, ["/mission/log"])]
    assert logs[0].level == Log.WARNING and "replanned" in logs[0].message


def test_ground_truth_pose_is_sim_state_in_the_plan_frame(run_file) -> None:
    path, model, _ = run_file
    origin = model.plan["origin"]
    for (_, _, pose_msg), (_, _, sim_msg) in list(zip(_messages(path, ["/auv/truth/pose"]), _messages(path, ["/mavlink/auv/rx/SIM_STATE"])))[::100]:
        fields = json.loads(sim_msg.data)
        pose = PoseInFrame.FromString(pose_msg.data).pose.position
        ned = pymap3d.geodetic2ned(fields["lat_int"] * 1e-7, fields["lon_int"] * 1e-7, fields["alt"], origin["lat_deg"], origin["lon_deg"], origin["alt_m"])
        assert [pose.x, pose.y, pose.z] == pytest.approx(list(ned), abs=1e-6)


def test_metadata_holds_versions_caller_fields_and_parameters(run_file) -> None:
    path, _, _ = run_file
    with open(path, "rb") as f:
        meta = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
    assert {"python", "pymavlink", "mcap", "command_line"} <= set(meta["coralguide"])
    assert meta["coralguide"]["plan_source"] == "synthetic"
    assert json.loads(meta["coralguide"]["vehicles"]) == {"auv": {"system_id": 1}, "asv": {"system_id": 2}}
    assert meta["parameters/auv"] == {"FS_PILOT_TIMEOUT": "3.0", "MAV_SYSID": "1"}


def test_chunks_hold_one_group_so_mission_topics_skip_the_telemetry(run_file) -> None:
    path, _, _ = run_file
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    topics = {c.id: c.topic for c in summary.channels.values()}
    for chunk in summary.chunk_indexes:
        names = {topics[i] for i in chunk.message_index_offsets}
        if "/mission/state" in names:
            assert all(not t.startswith("/mavlink/") for t in names)
        if "/mavlink/auv/rx" in names:
            assert all(t.count("/") == 3 and t.startswith("/mavlink/") for t in names)


def test_undecodable_frames_are_kept_raw(tmp_path: Path) -> None:
    path = tmp_path / "bad.mcap"
    with RunRecorder.open(path) as rec:
        rec.write_mavlink("asv", "rx", b"\xfd\x09garbage", T0)
        assert rec.undecodable_frames == 1
    msgs = _messages(path)
    assert [(c.topic, m.data) for _, c, m in msgs] == [("/mavlink/asv/rx", b"\xfd\x09garbage")]


def test_nan_and_numpy_values_become_strict_json(tmp_path: Path) -> None:
    path = tmp_path / "nan.mcap"
    with RunRecorder.open(path) as rec:
        rec.write_state({"vehicle_time_s": float("nan"), "skew_s": np.float64(0.5), "tether": None,
                         "vehicles": {"asv": {"estimate": {"position_ned": np.array([1.0, 2.0, 0.0]), "yaw_rad": float("inf")}}}}, T0)
    (_, _, msg), = _messages(path, ["/mission/state"])
    state = json.loads(msg.data)  # strict: json.loads would accept NaN, so check the text too
    assert b"NaN" not in msg.data and state["vehicle_time_s"] is None and state["skew_s"] == 0.5
    assert state["vehicles"]["asv"]["estimate"]["position_ned"] == [1.0, 2.0, 0.0] and msg.publish_time == T0


def test_bad_arguments_and_use_after_close_are_clear_errors(tmp_path: Path) -> None:
    rec = RunRecorder.open(tmp_path / "x.mcap")
    with pytest.raises(ValueError, match="vehicle 'rov'"):
        rec.write_mavlink("rov", "rx", b"", T0)
    with pytest.raises(ValueError, match="direction 'in'"):
        rec.write_mavlink("asv", "in", b"", T0)
    rec.close()
    rec.close()  # idempotent
    with pytest.raises(RecorderError, match="closed"):
        rec.write_event({"kind": "info"}, T0)


class _FakeClock:
    def __init__(self) -> None:
        self.now = 0.0
        self.lock = threading.Lock()

    def __call__(self) -> float:
        with self.lock:
            return self.now


def _readable_states(path: Path) -> int:
    with LogReader(path) as reader:
        return sum(1 for _ in reader.messages(["/mission/state"]))


def test_the_timer_flushes_when_no_call_comes(tmp_path: Path) -> None:
    """After the flush interval has passed on the recorder's clock, the data is in the file
    without any further call (read while the recorder is still open)."""
    clock = _FakeClock()
    path = tmp_path / "idle.mcap"
    with RunRecorder.open(path, flush_interval_s=0.5, clock=clock) as rec:
        rec.write_state({"state": "running"}, T0)
        assert _readable_states(path) == 0  # still in the open chunk
        with clock.lock:
            clock.now = 0.6
        deadline = time.monotonic() + 30.0
        while _readable_states(path) == 0 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert _readable_states(path) == 1


def test_a_call_past_the_interval_flushes_inline(tmp_path: Path) -> None:
    clock = _FakeClock()
    path = tmp_path / "inline.mcap"
    with RunRecorder.open(path, flush_interval_s=1000.0, clock=clock) as rec:
        rec.write_state({"state": "a"}, T0)
        clock.now = 1000.5
        rec.write_state({"state": "b"}, T0 + 1)
        assert _readable_states(path) == 2


def test_default_run_path_is_unique_under_runs(tmp_path: Path) -> None:
    from datetime import datetime, timezone

    from logs.paths import default_run_path

    when = datetime(2026, 12, 15, 5, 46, 12, tzinfo=timezone.utc)
    first = default_run_path("scenarios/my bop.toml", directory=tmp_path / "runs", now=when)
    assert first == tmp_path / "runs" / "20261215-054612-my_bop.mcap" and first.parent.is_dir()
    first.touch()
    assert default_run_path("scenarios/my bop.toml", directory=tmp_path / "runs", now=when).name == "20261215-054612-my_bop-2.mcap"


def test_a_planner_plan_is_recorded_as_the_plan_file_dict(tmp_path: Path) -> None:
    from coralguide.planfile import parse_plan

    path = tmp_path / "plan.mcap"
    with RunRecorder.open(path) as rec:
        rec.write_plan(planned("bop"), T0, plan_id=0)
    (_, _, msg), = _messages(path, ["/plan"])
    data = parse_plan(json.loads(msg.data)["plan"], "from the log")
    assert data.scenario == "bop" and len(data.t_s) == len(planned("bop")["t"])


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="needs /dev/full")
def test_a_full_disk_is_a_clear_error_and_leaves_no_thread() -> None:
    before = threading.active_count()
    with pytest.raises(RecorderError, match="/dev/full: cannot write the run log"):
        RunRecorder.open("/dev/full")
    assert threading.active_count() == before


def test_foxglove_messages_decode_from_the_schemas_in_the_file(run_file) -> None:
    """A reader that knows nothing of foxglove-schemas-protobuf (only the file's
    FileDescriptorSets) decodes the 3-D scene, as Foxglove does."""
    from mcap_protobuf.decoder import DecoderFactory

    path, model, _ = run_file
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        seen = {}
        for _schema, channel, _message, decoded in reader.iter_decoded_messages(topics=["/scene/world", "/auv/pose", "/tf", "/asv/location"]):
            seen.setdefault(channel.topic, decoded)
    assert set(seen) == {"/scene/world", "/auv/pose", "/tf", "/asv/location"}
    assert type(seen["/scene/world"]).DESCRIPTOR.full_name == "foxglove.SceneUpdate"
    assert seen["/asv/location"].latitude == pytest.approx(model.plan["origin"]["lat_deg"], abs=1e-3)
