"""The AUTO fallback: each vehicle's share of the plan uploaded as its own mission, by MAVSDK.

The missions are the ones ``coralguide export`` writes (``coralguide.export``: thinned
waypoints, speed changes, the ROV's depth as negative altitude), imported by MAVSDK from QGC
JSON and uploaded through its mission_raw plugin, one ``Mavsdk`` instance serving both
systems. An autopilot flying its own mission in AUTO does **not** wait for the other
vehicle: the plan's tether guarantees then hold only as far as both keep to its timing.
MAVSDK is told to identify as the GCS system id the vehicles expect.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass

from coralguide.export import qgc_plan_document, vehicle_mission
from coralguide.planfile import PlanData

WARNING = ("AUTO does not keep the two vehicles synchronized: each autopilot flies its own mission at its own pace, "
           "so the plan's tether guarantees hold only if both keep to its timing. Fly it with `coralguide run` for that.")
SYSTEM_IDS = {"auv": 1, "asv": 2}


class UploadError(RuntimeError):
    """An upload that could not be done, naming the vehicle and what to check."""


@dataclass(frozen=True)
class UploadReport:
    vehicle: str
    system_id: int
    items: int


def _mavsdk_url(connection: str) -> str:
    """``tcp:HOST:PORT`` / ``udpin:HOST:PORT`` / ``udpout:HOST:PORT`` in MAVSDK's spelling."""
    kind, _, rest = connection.partition(":")
    spelling = {"tcp": "tcpout://", "udpin": "udpin://", "udp": "udpin://", "udpout": "udpout://"}.get(kind.lower())
    if spelling is None:
        if connection.startswith("/dev/"):
            device, _, baud = connection.partition(",")
            return f"serial://{device}:{baud or 115200}"
        raise UploadError(f"connection {connection!r}: use tcp:HOST:PORT, udpin:HOST:PORT, udpout:HOST:PORT or a serial device")
    return spelling + rest


def upload(plan: PlanData, connections: dict[str, str], *, system_ids: dict[str, int] | None = None,
           gcs_system_id: int = 255, discover_timeout_s: float = 15.0) -> list[UploadReport]:
    """Upload each vehicle's mission; raises ``UploadError`` naming what failed."""
    from mavsdk import Configuration, ConnectionResult, Mavsdk
    from mavsdk.plugins.mission_raw import MissionRaw

    ids = system_ids or SYSTEM_IDS
    config = Configuration.create_manual(gcs_system_id, 190, True)
    instance = Mavsdk(config)
    try:
        for url in dict.fromkeys(_mavsdk_url(c) for c in connections.values()):  # one radio carrying both: added once
            if instance.add_any_connection(url) != ConnectionResult.SUCCESS:
                raise UploadError(f"MAVSDK could not open {url}")
        deadline = time.monotonic() + discover_timeout_s
        systems = {}
        while time.monotonic() < deadline and len(systems) < len(connections):
            systems = {s.get_system_id(): s for s in instance.get_systems()}
            time.sleep(0.1)
        reports = []
        for vehicle in connections:
            system = systems.get(ids[vehicle])
            if system is None:
                raise UploadError(f"{vehicle}: no system {ids[vehicle]} heard within {discover_timeout_s:g} s "
                                  f"(heard {sorted(systems)}); check the connection and its MAV_SYSID")
            document = qgc_plan_document(vehicle_mission(plan.raw, vehicle))
            mission_raw = MissionRaw(system)
            imported = mission_raw.import_qgroundcontrol_mission_from_string(json.dumps(document))
            mission_raw.upload_mission(imported.mission_items)
            reports.append(UploadReport(vehicle, ids[vehicle], len(imported.mission_items)))
        return reports
    except UploadError:
        raise
    except Exception as exc:  # noqa: BLE001 - MAVSDK's errors become one clear message
        raise UploadError(f"MAVSDK upload failed: {exc}") from None
    finally:
        instance.destroy()
        config.destroy()
