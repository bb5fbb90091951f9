"""The fault campaign, links: a lossy, late radio on both vehicles, and a 57 600 baud cap.

- 20 % loss, 100 ms ± 50 ms each way on both vehicles: the bop mission completes (or holds and
  says why); the mean deviation per axis, by the simulator's truth, against the same mission on
  clean links; the run log holds every frame the links received.
- 57 600 baud each way: the executor lowers the telemetry intervals to fit; the setpoints keep
  their rate (counted on the vehicles' clocks from the log); no queue grows without bound (the
  radio's overflow and backlog, the recorder's and the links' queues).

Times are simulated (the links' delays and rates too), the speed-up modest, the wall timeouts generous.
"""

from __future__ import annotations

import pytest

from tests.support.campaign import SPEEDUP, STALL_TOLERANT as OPTIONS, count_frames, mean_abs_m, record, setpoint_rates
from tests.support.flight_harness import fly_scenario

pytestmark = [pytest.mark.timeout(420), pytest.mark.flight, pytest.mark.wall_clock]
LOSSY = "loss=0.2,delay=0.1,jitter=0.05"


def _frame_counter(counts: dict):
    """A ``during`` that counts every frame the links receive from now on (and when it began)."""
    def during(executor, _proxies, _snapshots):
        for vehicle, adapter in executor.adapters.items():
            counts[vehicle] = {"frames": 0, "since_ns": None}

            def tap(direction, _raw, _msg, ns, c=counts[vehicle]):
                if direction == "rx":
                    c["since_ns"] = c["since_ns"] or ns
                    c["frames"] += 1
            adapter.link.add_tap(tap)
    return during


def test_20_percent_loss_and_100_ms_both_vehicles_bop(tmp_path):
    clean = fly_scenario("bop", first="asv", speedup=SPEEDUP, options=OPTIONS, stop_on_hold=True)
    assert clean.result.completed, clean.result.reason
    counts: dict = {}
    log = tmp_path / "lossy.mcap"
    lossy = fly_scenario("bop", first="asv", speedup=SPEEDUP, links=(LOSSY,), during=_frame_counter(counts), log_path=log,
                         options=OPTIONS, timeout_s=300)
    result = lossy.result
    assert result.completed or (result.state.value in ("aborted", "holding") and result.failsafes), result.reason
    links = lossy.sim_summary["links"]
    for vehicle in ("asv", "auv"):
        for direction in ("up", "down"):
            st = links[vehicle][direction]
            assert 0.17 <= st["lost"] / st["packets"] <= 0.23, (vehicle, direction, st)
    figures = []
    for vehicle in ("asv", "auv"):
        dev, base = mean_abs_m(lossy, vehicle), mean_abs_m(clean, vehicle)
        figures.append(f"{vehicle} mean |dev| N/E/D {dev} m (clean {base})")
        assert max(dev) <= max(0.5, 3 * max(base)), f"{vehicle}: {dev} m against {base} m on clean links"
        logged = count_frames(log, vehicle, "rx", since_ns=counts[vehicle]["since_ns"])
        assert logged == counts[vehicle]["frames"], f"{vehicle}: the log holds {logged} of the {counts[vehicle]['frames']} frames received"
    assert lossy.log_dropped == 0
    down = {v: links[v]["down"] for v in links}
    record("20 % loss + 100 ± 50 ms, both", f"{result.state.value} ({result.reason}); " + "; ".join(figures)
           + "; lost down " + ", ".join(f"{v} {d['lost'] / d['packets']:.1%}" for v, d in down.items())
           + f"; replans {result.replans}; log holds all {sum(c['frames'] for c in counts.values())} frames received")


def test_57600_baud_the_telemetry_is_fitted_and_the_setpoints_keep_their_rate(tmp_path):
    log = tmp_path / "radio.mcap"
    flight = fly_scenario("open", first="asv", speedup=min(SPEEDUP, 5.0), links=("rate=57600",), session={"link_rate_baud": 57600},
                          log_path=log, options=OPTIONS, stop_on_hold=True)
    assert flight.result.completed, flight.result.reason
    fitted = [e for e in flight.events if e.kind == "link" and "to fit 5760 B/s" in e.text]
    # The ROV's telemetry plus our setpoints and pilot input overfill 60 % of the radio: fitted.
    # The boat's may fit as asked (we send it less); then it must have stayed within the budget.
    assert "auv" in {e.vehicle for e in fitted}, "the ROV's telemetry was fitted to the radio"
    stamped = [s.vehicle_time_s for s in flight.snapshots if s.vehicle_time_s is not None]
    span_s = stamped[-1] - stamped[0]
    for vehicle in {"asv", "auv"} - {e.vehicle for e in fitted}:
        rx = flight.executor.adapters[vehicle].link.stats_snapshot().bytes_received / span_s
        assert rx <= 1.1 * 0.6 * 5760, f"{vehicle}: {rx:.0f} B/s of telemetry, not fitted to a 5760 B/s radio"
    rates = setpoint_rates(flight, log)
    for vehicle in ("asv", "auv"):
        assert rates[vehicle] >= 0.9 * 10.0, f"{vehicle}: {rates[vehicle]:.2f} setpoints per vehicle second"
    links = flight.sim_summary["links"]
    for vehicle in ("asv", "auv"):
        down = links[vehicle]["down"]
        assert down["overflowed"] <= 0.02 * down["packets"], f"{vehicle}: the radio dropped {down['overflowed']} of {down['packets']}"
        up = links[vehicle]["up"]
        assert up["overflowed"] == 0 and up["delivered"] == up["packets"], "everything sent to the vehicle got there"
        snap = flight.executor.adapters[vehicle].link.stats_snapshot()
        assert snap.dropped_by_subscribers == 0
    assert flight.log_dropped == 0
    factors = {e.vehicle: e.text.split("telemetry at ")[1].split("x")[0] for e in fitted}  # the last fit of each
    rtt = {v: flight.executor.adapters[v].link.stats.rtt_ms for v in ("asv", "auv")}
    record("57 600 baud cap", f"telemetry fitted to {factors} of the rates asked; setpoints "
           + ", ".join(f"{v} {r:.2f}/s" for v, r in rates.items()) + " (10 asked); radio overflow "
           + ", ".join(f"{v} {links[v]['down']['overflowed']}/{links[v]['down']['packets']}" for v in links)
           + f", max backlog {max(links[v]['down']['max_backlog_s'] for v in links):.2f} s; last RTT (wall) {rtt} ms")
