"""One guidance per vehicle, chosen by its adapter and role; the surface BlueROV2's targets on the wire."""

from __future__ import annotations

import math

import numpy as np
import pytest
from tests.support.memory_link import MemoryTransport, VehicleVoice, sent_messages
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from hardware.ardurover import ArduRoverAdapter
from hardware.ardusub import ArduSubAdapter
from hardware.frames import FrameMap, GeoPoint
from hardware.link import LinkOptions, MavlinkLink
from hardware.setpoints import MASK_POSVEL_YAW
from hardware.transport import ConnectionSpec, parse_connection
from mission.executor.plan_track import PlanPoint
from mission.executor.vehicle_guidance import (
    BoatGuidancePath, RovGuidance, SurfaceRovGuidance, SurfaceRovOptions, guidance_for,
)  # fmt: skip
from mission.executor.vehicle_profile import RoverProfile, SubProfile

ORIGIN = GeoPoint(55.9097, -3.3206, 0.0)


def _adapter(kind, name: str, mav_type: int):
    transports: list[MemoryTransport] = []

    def make(spec: ConnectionSpec) -> MemoryTransport:
        transports.append(MemoryTransport(spec))
        return transports[-1]

    link = MavlinkLink(parse_connection("tcp:127.0.0.1:5799"), name=name, options=LinkOptions(), transport_factory=make)
    adapter = kind(link, plan_origin=ORIGIN, name=name)
    link.start()
    link.feed(VehicleVoice(2).heartbeat(mav_type))
    assert adapter.wait_heartbeat(2.0) is not None
    return adapter, transports[0]


def test_each_adapter_and_role_gets_its_guidance():
    sub, _ = _adapter(ArduSubAdapter, "asv", mavlink2.MAV_TYPE_SUBMARINE)
    boat, _ = _adapter(ArduRoverAdapter, "asv", mavlink2.MAV_TYPE_SURFACE_BOAT)
    try:
        assert isinstance(guidance_for(sub, surface=True), SurfaceRovGuidance)
        assert isinstance(guidance_for(sub, surface=False), RovGuidance)
        assert isinstance(guidance_for(boat, surface=True), BoatGuidancePath)
        with pytest.raises(TypeError, match="underwater role"):
            guidance_for(boat, surface=False)
    finally:
        sub.link.close()
        boat.link.close()


def test_each_guidance_carries_the_profile_of_its_firmware_and_role():
    sub, _ = _adapter(ArduSubAdapter, "asv", mavlink2.MAV_TYPE_SUBMARINE)
    boat, _ = _adapter(ArduRoverAdapter, "asv", mavlink2.MAV_TYPE_SURFACE_BOAT)
    try:
        for guidance, firmware, surface in ((guidance_for(sub, surface=True), SubProfile, True),
                                            (guidance_for(sub, surface=False), SubProfile, False),
                                            (guidance_for(boat, surface=True), RoverProfile, True)):
            profile = guidance.profile
            assert isinstance(profile, firmware) and profile.role.surface is surface and profile.adapter is guidance.adapter
            assert profile.has_gps is profile.waits_for_home is (firmware is RoverProfile) is not profile.needs_origin
            names = {r.names[0] for r in profile.param_rules(gcs_system_id=255, plan_speed_m_s=0.5)}
            assert ("FS_PILOT_TIMEOUT" in names) is (firmware is SubProfile)
    finally:
        sub.link.close()
        boat.link.close()


def test_surface_bluerov2_is_sent_the_plan_at_the_surface_depth_with_its_path_heading():
    sub, transport = _adapter(ArduSubAdapter, "asv", mavlink2.MAV_TYPE_SUBMARINE)
    try:
        sub.set_frame_map(FrameMap((1.0, -2.0, 0.0), "test"))  # plan = EKF + offset
        transport.take()
        guidance = SurfaceRovGuidance(sub, SurfaceRovOptions(surface_depth_m=0.05))
        heading = math.radians(30.0)
        point = PlanPoint(np.array([4.0, 5.0, 0.0]), np.array([0.2, 0.1, 0.3]), heading)
        sent = guidance.send(point, 0.5, None, 0.1)
        assert np.allclose(sent.position_ned, [4.0, 5.0, 0.05])  # plan frame, a few centimetres down
        assert np.allclose(sent.velocity_ned, [0.1, 0.05, 0.0])  # scaled by the clock, never vertical
        assert sent.yaw_rad == pytest.approx(heading)
        targets = [m for m in sent_messages(transport) if m.get_type() == "SET_POSITION_TARGET_LOCAL_NED"]
        assert len(targets) == 1
        t = targets[0]
        assert t.type_mask == MASK_POSVEL_YAW and t.coordinate_frame == mavlink2.MAV_FRAME_LOCAL_NED
        assert (t.x, t.y, t.z) == pytest.approx((3.0, 7.0, 0.05))  # the vehicle's EKF frame
        assert (t.vx, t.vy, t.vz) == pytest.approx((0.1, 0.05, 0.0)) and t.yaw == pytest.approx(heading)
    finally:
        sub.link.close()
