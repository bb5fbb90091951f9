"""The live view: a WebSocket client on loopback subscribes to the recorder's channels
(Foxglove WebSocket protocol) and receives the poses as they are recorded."""

from __future__ import annotations

import asyncio
import json
import struct
from pathlib import Path

import pytest
import websockets
from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from logs.live import LiveServer, parse_endpoint
from logs.recorder import RunRecorder

T0 = 1_765_780_000_000_000_000
TIMEOUT_S = 30.0


def _state(i: int) -> dict:
    return {"vehicle_time_s": 10.0 + i, "state": "running",
            "vehicles": {"auv": {"estimate": {"position_ned": [1.0 + i, 2.0, 3.0], "yaw_rad": 0.0}}}}  # fmt: skip


async def _next_json(ws, op: str) -> dict:
    while True:
        message = await asyncio.wait_for(ws.recv(), TIMEOUT_S)
        if isinstance(message, str) and json.loads(message)["op"] == op:
            return json.loads(message)


async def _client(url: str, rec: RunRecorder) -> tuple[list[PoseInFrame], dict[str, dict]]:
    async with websockets.connect(url, subprotocols=["foxglove.sdk.v1"], open_timeout=TIMEOUT_S) as ws:
        advertised = {c["topic"]: c for c in (await _next_json(ws, "advertise"))["channels"]}
        pose = advertised["/auv/pose"]
        await ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": 7, "channelId": pose["id"]}]}))
        poses: list[PoseInFrame] = []
        i = 1
        while len(poses) < 3 and i < 2000:
            # Keep recording until the subscription is live and three poses have come.
            rec.write_state(_state(i), T0 + i * 100_000_000)
            i += 1
            try:
                message = await asyncio.wait_for(ws.recv(), 0.05)
            except asyncio.TimeoutError:
                continue
            if isinstance(message, bytes) and message[0] == 0x01:
                sub_id, log_time = struct.unpack_from("<IQ", message, 1)
                assert sub_id == 7 and log_time >= T0
                poses.append(PoseInFrame.FromString(message[13:]))
        # A channel that appears later is advertised too.
        msg = mavlink2.MAVLink_heartbeat_message(12, 3, 0x81, 4, 4, 3)
        rec.write_mavlink("auv", "rx", bytes(msg.pack(mavlink2.MAVLink(None, srcSystem=1, srcComponent=1))), T0 + i * 100_000_000)
        later = await _next_json(ws, "advertise")
        for c in later["channels"]:
            advertised[c["topic"]] = c
        return poses, advertised


def test_a_websocket_client_receives_poses_live(tmp_path: Path) -> None:
    with LiveServer(port=0) as live, RunRecorder.open(tmp_path / "live.mcap", live=live) as rec:
        assert live.host == "127.0.0.1" and live.url == f"ws://127.0.0.1:{live.port}"
        rec.write_state(_state(0), T0)  # the channels exist before the client connects
        poses, advertised = asyncio.run(asyncio.wait_for(_client(live.url, rec), 4 * TIMEOUT_S))
    assert len(poses) == 3
    xs = [p.pose.position.x for p in poses]
    assert xs == sorted(xs) and all(p.frame_id == "plan_ned" and p.pose.position.y == 2.0 for p in poses)
    assert advertised["/auv/pose"]["schemaName"] == "foxglove.PoseInFrame" and advertised["/auv/pose"]["encoding"] == "protobuf"
    assert advertised["/mission/state"]["encoding"] == "json"
    assert "/mavlink/auv/rx/HEARTBEAT" in advertised and "/mavlink/auv/rx" not in advertised  # raw bytes are not served


async def _late_subscriber(url: str) -> bytes:
    async with websockets.connect(url, subprotocols=["foxglove.sdk.v1"], open_timeout=TIMEOUT_S) as ws:
        advertised = {c["topic"]: c for c in (await _next_json(ws, "advertise"))["channels"]}
        await ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": 3, "channelId": advertised["/scene/world"]["id"]}]}))
        while True:
            message = await asyncio.wait_for(ws.recv(), TIMEOUT_S)
            if isinstance(message, bytes) and message[0] == 0x01:
                return message[13:]


def test_a_client_that_connects_later_gets_the_world_and_plan(tmp_path: Path) -> None:
    from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
    from run_samples import planned

    plan = planned("bop")
    with LiveServer(port=0) as live, RunRecorder.open(tmp_path / "late.mcap", live=live) as rec:
        rec.write_plan(plan, T0)  # written once, before anyone watches
        data = asyncio.run(asyncio.wait_for(_late_subscriber(live.url), 4 * TIMEOUT_S))
    scene = SceneUpdate.FromString(data)
    obstacles = next(e for e in scene.entities if e.id == "world/obstacles")
    assert len(obstacles.cubes) + len(obstacles.cylinders) + len(obstacles.spheres) == len(plan["obstacles"])


def test_endpoint_parsing_defaults_to_loopback() -> None:
    assert parse_endpoint(None) == ("127.0.0.1", 8765)
    assert parse_endpoint("9000") == ("127.0.0.1", 9000)
    assert parse_endpoint(":9001") == ("127.0.0.1", 9001)
    assert parse_endpoint("0.0.0.0:9002") == ("0.0.0.0", 9002)
    with pytest.raises(ValueError, match="HOST:PORT"):
        parse_endpoint("localhost:http")


def test_a_taken_port_is_a_clear_error() -> None:
    from logs.live import LiveServerError

    with LiveServer(port=0) as first:
        with pytest.raises(LiveServerError, match="pick another --foxglove"):
            LiveServer(port=first.port)
