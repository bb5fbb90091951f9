"""One radio for the pair, on the built-in simulator (``sitl.radio``), judged by the simulator's truth.

- Over one clean radio, the e2e's mission (bop, the boat first, a 0.2 m/s current) is flown within
  the e2e's bounds (``test_e2e``: arrival skew, goal, mean deviation, tether, no contact).
- Over one lossy 57 600 baud radio (10 % loss each way), both vehicles' telemetry is fitted into the
  one radio (one budget, setpoints first): the setpoints keep their rate for each vehicle, the radio
  does not overflow, and the mission completes within 3x the clean radio's deviation (0.5 m floor).
- The radio cut is both vehicles lost at once: one failsafe event, the radio's, saying what each
  vehicle's own failsafe will do, not two unrelated link losses.
"""

from __future__ import annotations

import time
from dataclasses import replace

import pytest

from tests.support.campaign import STALL_TOLERANT, mean_abs_m, record, setpoint_rates
from tests.support.flight_harness import DEFAULT_OPTIONS, fly_scenario, wait_for_state
from test_e2e import CURRENT_M_S, MAX_GOAL_MM, MAX_MEAN_MM, MAX_SKEW_S

pytestmark = [pytest.mark.timeout(420), pytest.mark.flight]
SPEEDUP = 10.0


def _judge_like_the_e2e(flight) -> None:
    assert flight.result.completed, f"{flight.result.state}: {flight.result.reason}"
    flight.assert_no_contact_in_flight()
    truth = flight.truth
    assert truth["tether"]["ratio_max"] <= 1.0, f"true tether chord {truth['tether']['ratio_max']:.3f} of its length"
    for w in truth["arrivals"]["waypoints"]:
        if "skew_s" in w:
            assert abs(w["skew_s"]) <= MAX_SKEW_S, f"waypoint {w['index']}: arrival skew {w['skew_s']:.2f} s"
    for vehicle in ("asv", "auv"):
        stats = truth["deviation"][vehicle]
        assert stats["samples"] > 100
        assert max(stats["mean_abs_mm"]) <= MAX_MEAN_MM[vehicle], f"{vehicle} mean deviation {stats['mean_abs_mm']} mm"
        goal = truth["goals"][vehicle]
        assert goal["plan_done"] and goal["end_mm"] <= MAX_GOAL_MM, f"{vehicle} ends {goal['end_mm']} mm from its goal"


def _worst_skew_s(flight) -> float:
    return max((abs(w["skew_s"]) for w in flight.truth["arrivals"]["waypoints"] if "skew_s" in w), default=0.0)


def test_the_e2e_mission_over_one_radio_within_the_e2e_bounds():
    options = replace(DEFAULT_OPTIONS, current_reserve_m_s=CURRENT_M_S)
    flight = fly_scenario("bop", first="asv", current=(0.0, CURRENT_M_S, 0.0), speedup=SPEEDUP, stop_on_hold=True,
                          options=options, radio=True)
    links = [e.text for e in flight.events if e.kind == "preflight" and e.data.get("item") == "link"]
    assert len(links) == 2 and all("the one radio" in t for t in links), links
    _judge_like_the_e2e(flight)
    radio = flight.executor.adapters["asv"].link.radio.snapshot()
    assert radio.share_rx["asv"] > 0.2 and radio.share_rx["auv"] > 0.2
    record("one radio, clean", f"deviation {[flight.truth['deviation'][v]['mean_abs_mm'] for v in ('asv', 'auv')]} mm; "
           f"worst skew {_worst_skew_s(flight):.2f} s; {radio.describe().split(': ', 1)[1]}")


def test_a_lossy_57600_baud_radio_one_budget_for_both(tmp_path):
    clean = fly_scenario("open", first="asv", speedup=5.0, options=STALL_TOLERANT, stop_on_hold=True, radio=True)
    assert clean.result.completed, clean.result.reason
    log = tmp_path / "radio.mcap"
    flight = fly_scenario("open", first="asv", speedup=5.0, links=("loss=0.1,rate=57600",), session={"link_rate_baud": 57600},
                          log_path=log, options=STALL_TOLERANT, stop_on_hold=True, radio=True, timeout_s=300)
    assert flight.result.completed, flight.result.reason
    fitted = [e.text for e in flight.events if e.kind == "link" and e.text.startswith("radio: telemetry at")]
    assert fitted and all("to fit 5760 B/s" in t for t in fitted), "both vehicles' telemetry fitted into the one radio"
    rates = setpoint_rates(flight, log)
    for vehicle, rate in rates.items():
        assert rate >= 0.85 * 10.0, f"{vehicle}: {rate:.2f} setpoints per vehicle second over the shared radio"
    down = flight.sim_summary["links"]["radio"]["down"]
    assert 0.07 <= down["lost"] / down["packets"] <= 0.13, down
    assert down["overflowed"] <= 0.02 * down["packets"], f"the radio dropped {down['overflowed']} of {down['packets']}"
    for vehicle in ("asv", "auv"):
        dev, base = mean_abs_m(flight, vehicle), mean_abs_m(clean, vehicle)
        assert max(dev) <= max(0.5, 3 * max(base)), f"{vehicle}: {dev} m against {base} m on the clean radio"
    radio = flight.executor.adapters["asv"].link.radio.snapshot()
    assert 5.0 <= radio.loss_pct <= 15.0, radio.describe()
    record("one radio, 10 % loss, 57 600 baud", f"{fitted[-1]}; setpoints {', '.join(f'{v} {r:.2f}/s' for v, r in rates.items())}; "
           f"deviation {[mean_abs_m(flight, v) for v in ('asv', 'auv')]} m (clean {[mean_abs_m(clean, v) for v in ('asv', 'auv')]}); "
           f"overflow {down['overflowed']}/{down['packets']}; {radio.describe().split(': ', 1)[1]}")


@pytest.mark.wall_clock
def test_the_radio_cut_is_one_event_saying_what_each_vehicle_does():
    def cut(executor, proxies, snapshots):
        if wait_for_state(snapshots, "running", 60.0, after_plan_s=3.0):
            proxies["link"].drop(0.6)  # 6 s of vehicle time: past our 1.5 s link loss, past both vehicles' 5 s GCS failsafe
        time.sleep(3.0)
        executor.stop()

    flight = fly_scenario("open", first="asv", speedup=SPEEDUP, proxied=("link",), during=cut, radio=True, timeout_s=120)
    losses = [e for e in flight.events if e.kind == "failsafe" and e.data.get("failsafe") == "link" and not e.data.get("cleared")]
    assert len(losses) == 1, [e.text for e in losses]
    text = losses[0].text
    assert losses[0].vehicle is None and "both vehicles unreachable at once" in text, text
    assert "the boat:" in text and "the ROV:" in text and "FS_GCS_ENABLE=" in text, text
    assert "GCS loss disarms" in text, text  # the simulated ArduSub's FS_GCS_ENABLE 2
    lost = [e for e in flight.events if e.kind == "link" and "nothing heard" in e.text]
    assert {e.vehicle for e in lost} == {"asv", "auv"}, "each link still says it went silent"
    record("one radio cut", text)
