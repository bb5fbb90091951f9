"""The simulated Underwater GPS: its error model's statistics, and its HTTP API through the
real client (``hardware.ugps``), in process and as ``coralguide sitl --ugps`` serves it."""

from __future__ import annotations

import math
import os
import re
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from coralguide.geodesy import GeoPoint
from hardware.frames import GeoPoint, geodetic_to_plan
from hardware.ugps import UgpsClient
from hardware.ugps_feed import UgpsFeed, fix_to_plan_ne
from sitl.ugps_model import UgpsEmulation, UgpsErrorModel
from sitl.ugps_server import UgpsServer

pytestmark = pytest.mark.timeout(90)

ORIGIN = GeoPoint(59.9, 10.7, 0.0)
DT = 0.02


def _run(emulation: UgpsEmulation, duration_s: float, rov, boat=lambda t: (np.zeros(3), 0.0), depth_every_s: float = 0.25):
    """Step ``emulation`` for ``duration_s`` with the ROV at ``rov(t)`` and the boat at ``boat(t)``
    (position, heading), sending the true depth every ``depth_every_s``."""
    next_depth = 0.0
    for k in range(int(duration_s / DT)):
        t = k * DT
        p = rov(t)
        if t >= next_depth:
            emulation.set_external_depth(float(p[2]), 12.0)
            next_depth = t + depth_every_s
        b, heading = boat(t)
        emulation.step(t, p, b, heading)


def _errors(emulation: UgpsEmulation):
    """Horizontal error (m) of each valid fix against the truth it describes, with its record."""
    return [(math.hypot(r.x_m - r.true_x_m, r.y_m - r.true_y_m), r) for r in emulation.records if r.valid]


def test_noise_grows_with_slant_range_and_the_bearing_bias_is_drawn_per_run() -> None:
    model = UgpsErrorModel(dropout_every_s=0.0, outlier_probability=0.0)
    near, far = UgpsEmulation(ORIGIN, 3, model=model), UgpsEmulation(ORIGIN, 3, model=model)
    _run(near, 200.0, lambda t: np.array([8.0, 0.0, 5.0]))
    _run(far, 200.0, lambda t: np.array([0.0, 60.0, 10.0]))
    near_e = np.array([e for e, _ in _errors(near)])
    far_e = np.array([e for e, _ in _errors(far)])
    # the model: per-axis sigma 1 % of slant + 0.1 m, then a bearing bias of 1-2 degrees
    assert near.bearing_bias_deg == far.bearing_bias_deg and 1.0 <= abs(near.bearing_bias_deg) <= 2.0
    for errors, emulation in ((near_e, near), (far_e, far)):
        r = emulation.records[-1]
        sigma, bias_m = 0.01 * r.slant_m + 0.1, r.slant_m * math.radians(abs(emulation.bearing_bias_deg))
        assert r.std_m == pytest.approx(sigma, rel=0.01)
        # median of |bias + 2D Gaussian| lies between the bias and bias + 1.2 sigma (Rayleigh median)
        assert bias_m * 0.8 < np.median(errors) < bias_m + 1.4 * sigma
    assert np.median(far_e) > 4 * np.median(near_e)
    # the bias is a rotation: the mean bearing of the fixes is off by it
    rec = [r for _, r in _errors(far)]
    bearing = np.degrees([math.atan2(r.y_m, r.x_m) - math.atan2(r.true_y_m, r.true_x_m) for r in rec])
    assert np.mean(bearing) == pytest.approx(far.bearing_bias_deg, abs=0.15)
    assert UgpsEmulation(ORIGIN, 4).bearing_bias_deg != near.bearing_bias_deg


def test_outliers_are_rare_and_5_to_20_m() -> None:
    emulation = UgpsEmulation(ORIGIN, 5, model=UgpsErrorModel(dropout_every_s=0.0))
    _run(emulation, 1200.0, lambda t: np.array([10.0, 5.0, 8.0]))
    errors = _errors(emulation)
    big = [e for e, r in errors if e > 3.0]
    flagged = [r for _, r in errors if r.outlier]
    assert len(errors) > 4000
    assert 0.004 < len(big) / len(errors) < 0.02 and len(big) == len(flagged)
    assert all(4.0 < e < 21.0 for e in big)


def test_rate_falls_with_range_and_fixes_are_half_a_second_late() -> None:
    model = UgpsErrorModel(dropout_every_s=0.0, outlier_probability=0.0)
    near = UgpsEmulation(ORIGIN, 6, model=model)
    _run(near, 60.0, lambda t: np.array([-10.0 + 1.0 * t * 0.2, 5.0, 6.0]))  # 10-16 m, moving 0.2 m/s
    far = UgpsEmulation(ORIGIN, 6, model=model)
    _run(far, 60.0, lambda t: np.array([90.0, 0.0, 20.0]))
    rate = lambda e: (len(e.records) - 1) / (e.records[-1].published_s - e.records[0].published_s)  # noqa: E731
    assert rate(near) == pytest.approx(4.0, rel=0.08) and rate(far) == pytest.approx(model.rate_hz(92.2), rel=0.1)
    assert 1.0 <= rate(far) < 1.5
    assert all(r.published_s - r.described_s == pytest.approx(0.5) for r in near.records)
    # a fast ROV: the fix matches where it was half a second before it was published
    fast = UgpsEmulation(ORIGIN, 6, model=model)
    _run(fast, 30.0, lambda t: np.array([5.0, -10.0 + 1.5 * t, 5.0]))
    r = fast.records[-1]
    assert abs(r.true_rov_ne_m[1] - (-10.0 + 1.5 * r.described_s)) < 0.05


def test_dropouts_and_a_missing_depth_give_no_valid_fix() -> None:
    emulation = UgpsEmulation(ORIGIN, 8, model=UgpsErrorModel(dropout_every_s=40.0, outlier_probability=0.0))
    _run(emulation, 600.0, lambda t: np.array([10.0, 0.0, 5.0]))
    valid = np.array([r.valid for r in emulation.records])
    times = np.array([r.published_s for r in emulation.records])
    gaps = []  # the invalid stretches (s)
    start = None
    for t, v in zip(times, valid):
        if not v and start is None:
            start = t
        elif v and start is not None:
            gaps.append(t - start)
            start = None
    assert 5 <= len(gaps) <= 25 and all(1.5 < g < 8.5 for g in gaps)
    assert 0.01 < 1 - valid.mean() < 0.2
    # the Locator A1 without an external depth: nothing, and z is the depth last sent
    silent = UgpsEmulation(ORIGIN, 8)
    _run(silent, 10.0, lambda t: np.array([10.0, 0.0, 5.0]), depth_every_s=1e9)  # one depth at t=0 only
    assert [r.valid for r in silent.records if r.published_s > 3.0] == [False] * len([r for r in silent.records if r.published_s > 3.0])
    assert all(r.z_m == 5.0 for r in silent.records)


def test_same_seed_same_errors() -> None:
    runs = []
    for seed in (21, 21, 22):
        emulation = UgpsEmulation(ORIGIN, seed)
        _run(emulation, 60.0, lambda t: np.array([10.0 + 0.3 * t, 4.0, 6.0]))
        runs.append([(r.published_s, r.x_m, r.y_m, r.valid) for r in emulation.records])
    assert runs[0] == runs[1] and runs[0] != runs[2]


def test_the_api_through_the_real_client_from_an_antenna_on_a_moving_boat() -> None:
    """A boat heading east at 0.5 m/s, the ROV 15 m ahead of it and 8 m deep: the acoustic frame
    is the boat's (x forward = east here), the global fix lands on the ROV."""
    model = UgpsErrorModel(dropout_every_s=0.0, outlier_probability=0.0, bearing_bias_deg=(1.0, 1.0))
    plan_origin = GeoPoint(ORIGIN.lat_deg, ORIGIN.lon_deg, ORIGIN.alt_m)
    with UgpsServer("127.0.0.1", 0, origin=ORIGIN, seed=9, model=model) as server:
        client = UgpsClient(server.url, timeout_s=2.0)
        assert client.about().api_versions == ("v1",)
        now = [0.0]
        truth: dict[float, np.ndarray] = {}
        rov = lambda t: np.array([3.0, 15.0 + 0.5 * t, 8.0])  # noqa: E731
        fixes = []
        feed = UgpsFeed(client, rate_hz=4.0, on_fix=fixes.append, depth_source=lambda: (float(rov(now[0])[2]), 11.0),
                        clock=lambda: now[0], latency_s=model.latency_s)
        assert not client.locator_acoustic().valid  # nothing yet
        for k in range(int(40.0 / DT)):
            now[0] = t = k * DT
            truth[round(t, 2)] = rov(t)
            server.update(t, rov(t), np.array([0.0, 0.5 * t, 0.0]), math.pi / 2, (0.0, 0.5, 0.0))
            if k % 12 == 0:  # poll at ~4 Hz of simulated time
                feed.poll_once()
        assert server.requests["/api/v1/external/depth"] == feed.counters.depth_sent > 100
    assert feed.counters.failures == 0 and feed.counters.stale_repeats > 0
    assert 90 < len(fixes) < 170  # ~4 Hz of updates at 15 m, some between two polls
    rel = fixes[-1].relative
    assert rel.x_m == pytest.approx(15.0, abs=1.5) and rel.y_m == pytest.approx(-3.0, abs=1.5) and rel.z_m == 8.0
    errors = []
    for fix in fixes:
        ne = fix_to_plan_ne(fix, plan_origin)
        described = truth[round(round(fix.measured_s / DT) * DT, 2)]
        errors.append(float(np.hypot(*(ne - described[:2]))))
    # 0.27 m sigma per axis, 1 degree at 17 m (0.3 m), the master's 0.3 m GPS error
    assert np.median(errors) < 1.2 and max(errors) < 2.5


def test_master_position_and_fixed_antenna_heading() -> None:
    model = UgpsErrorModel(master_gps_sigma_m=0.0, master_heading_noise_deg=0.0, dropout_every_s=0.0, outlier_probability=0.0)
    with UgpsServer("127.0.0.1", 0, origin=ORIGIN, seed=1, model=model, antenna_plan_ne_m=(10.0, -5.0),
                    antenna_heading_deg=90.0) as server:
        client = UgpsClient(server.url)
        for k in range(200):
            if k % 10 == 0:
                client.send_external_depth(4.0, 10.0)
            server.update(k * DT, np.array([10.0, 15.0, 4.0]), np.array([99.0, 99.0, 0.0]), 0.0)
        master = client.master()
        plan_origin = GeoPoint(ORIGIN.lat_deg, ORIGIN.lon_deg, 0.0)
        assert master.heading_deg == 90.0 and master.valid and master.sog_m_s == 0.0 and master.cog_deg is None
        assert geodetic_to_plan(GeoPoint(master.lat_deg, master.lon_deg), plan_origin)[:2] == pytest.approx([10.0, -5.0], abs=0.05)
        rel = client.locator_acoustic(filtered=False)
        # the ROV 20 m east of an antenna facing east: straight ahead
        assert rel.valid and rel.x_m == pytest.approx(20.0, abs=1.5) and abs(rel.y_m) < 1.5
        client.send_locator_orientation(123.0)
        for k in range(200, 260):
            server.update(k * DT, np.array([10.0, 15.0, 4.0]), np.zeros(3), 0.0)
        assert client.locator_global().orientation_deg == 123.0


def test_coralguide_sitl_serves_the_api_and_prints_it() -> None:
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    cmd = [sys.executable, "-m", "coralguide.cli", "sitl", "tank", "--asv", "tcpin:127.0.0.1:0", "--auv", "tcpin:127.0.0.1:0",
           "--dvl", "off", "--ugps", "127.0.0.1:0", "--speedup", "2", "--fast-boot"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        url = None
        deadline = time.monotonic() + 30
        while url is None and time.monotonic() < deadline:
            line = proc.stdout.readline()
            if not line:
                break
            found = re.match(r"\s+AUV Underwater GPS .*antenna on the boat.*: (http://127\.0\.0\.1:\d+)", line)
            url = found.group(1) if found else None
        assert url, "the Underwater GPS endpoint was not printed"
        client = UgpsClient(url, timeout_s=2.0)
        assert client.about().product_name.startswith("Underwater GPS G2")
        deadline = time.monotonic() + 20
        rel = None
        while time.monotonic() < deadline:
            client.send_external_depth(0.5, 12.0)
            rel = client.locator_acoustic()
            if rel.valid:
                break
            time.sleep(0.1)
        assert rel is not None and rel.valid and rel.std_m > 0.1
        assert client.locator_global().valid and client.master().valid
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=15)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0 and "Traceback" not in err, err


def test_sitl_refuses_a_bad_ugps_option_and_warns_of_every_interface() -> None:
    from sitl.command import listening_warnings, parse_ugps, parse_ugps_antenna

    assert parse_ugps("off") is None and parse_ugps("127.0.0.1:8094") == ("127.0.0.1", 8094)
    with pytest.raises(ValueError, match=r"--ugps 'localhost': expected HOST:PORT"):
        parse_ugps("localhost")
    assert parse_ugps_antenna("boat") is None and parse_ugps_antenna("3,-4") == ((3.0, -4.0), 0.0)
    assert parse_ugps_antenna("3,-4,90") == ((3.0, -4.0), 90.0)
    with pytest.raises(ValueError, match=r"--ugps-antenna 'pier': expected 'boat' or N,E\[,HEADING\]"):
        parse_ugps_antenna("pier")
    warnings = listening_warnings([], [], None, ("0.0.0.0", 8094))
    assert warnings and "--ugps 0.0.0.0:8094 serves the Underwater GPS on every network interface" in warnings[0]


def test_a_turning_boat_does_not_swing_the_global_fix() -> None:
    """The topside places a round with its heading at the round's instant: a boat turning 40 degrees
    a second (as a BlueBoat pivots at a plan's start) with the ROV 8 m off must not rotate the global
    fix about the antenna by the turn since the topside's last 1 Hz master update (metres at 8 m)."""
    model = UgpsErrorModel(master_gps_sigma_m=0.0, dropout_every_s=0.0, outlier_probability=0.0, bearing_bias_deg=(1.0, 1.0))
    emulation = UgpsEmulation(ORIGIN, seed=4, model=model)
    rate = math.radians(40.0)
    _run(emulation, 30.0, rov=lambda t: np.array([8.0, 0.0, 5.0]), boat=lambda t: (np.zeros(3), (rate * t) % (2 * math.pi)))
    plan_origin = GeoPoint(ORIGIN.lat_deg, ORIGIN.lon_deg, 0.0)
    errors = [float(np.hypot(*(geodetic_to_plan(GeoPoint(r.lat_deg, r.lon_deg), plan_origin)[:2] - np.array(r.true_rov_ne_m))))
              for r in emulation.records if r.valid]
    assert len(errors) > 60
    # 0.19 m sigma per axis at 9.4 m slant, 1 degree of bias (0.14 m), 0.2 degrees of heading noise
    assert max(errors) < 1.0 and float(np.median(errors)) < 0.4, (max(errors), float(np.median(errors)))
