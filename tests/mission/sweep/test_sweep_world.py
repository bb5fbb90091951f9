"""The sweep's world (mission.sweep.world): presets, the drawn faults, their replay and trigger."""

from __future__ import annotations

import argparse
import shlex
from types import SimpleNamespace

import pytest
from hypothesis import given, settings, strategies as st

from coralguide.cli import build_parser
from mission.sweep.cli import sweep_world
from mission.sweep.spec import SweepOptions, draw_run
from mission.sweep.world import FAULT_SHARE, FAULT_WINDOW, FAULTS, SEA, FaultDraw, FaultTrigger, WorldOptions, draw_fault, parse_fault_at


def _args(*argv: str) -> argparse.Namespace:
    return build_parser().parse_args(["evaluate", "--fly", *argv])


def test_the_sea_preset_and_options_given_beside_it():
    world, current_max, variation = sweep_world(_args("--world", "sea"))
    assert world == SEA and current_max == 0.3 and variation == (0.05, 60.0)
    assert SEA.simulator_config() == {"estimation_error": "realistic", "sea_state": 3.0, "links": ("loss=0.05,delay=0.05,jitter=0.02",)}
    world, current_max, _ = sweep_world(_args("--world", "sea", "--estimation-error", "poor", "--faults", "none", "--current-max", "0.1"))
    assert (world.estimation_error, world.faults, world.sea_state, current_max) == ("poor", "none", 3.0, 0.1)
    world, current_max, variation = sweep_world(_args())
    assert world == WorldOptions() and world.simulator_config() == {} and current_max == 0.3 and variation is None


@pytest.mark.parametrize("kwargs, field", [({"estimation_error": "bad"}, "--estimation-error"), ({"sea_state": 7}, "--sea-state"),
                                           ({"faults": "all"}, "--faults")])
def test_a_bad_world_names_its_option(kwargs, field):
    with pytest.raises(ValueError, match=field):
        WorldOptions(**kwargs)


def test_faults_are_drawn_in_about_one_run_in_five_from_the_whole_list_inside_their_window():
    draws = [draw_fault(seed, "random") for seed in range(2000)]
    drawn = [d for d in draws if d is not None]
    assert abs(len(drawn) / len(draws) - FAULT_SHARE) < 0.03
    assert {d.name for d in drawn} == set(FAULTS)
    assert all(FAULT_WINDOW[0] <= d.at_plan_share <= FAULT_WINDOW[1] for d in drawn)
    assert draws == [draw_fault(seed, "random") for seed in range(2000)], "the seed alone decides"
    assert all(draw_fault(seed, "none") is None for seed in range(100))


@settings(max_examples=100, deadline=None)
@given(index=st.integers(0, 3000))
def test_a_run_of_the_sea_replays_as_a_demo_of_the_same_world_and_fault(index):
    spec = draw_run(SweepOptions(scenarios=("bop",), runs=index + 1, world=SEA), index)
    args = build_parser().parse_args(shlex.split(spec.replay_command())[1:])
    assert (args.estimation_error, args.sea_state, args.link) == (SEA.estimation_error, SEA.sea_state, SEA.link)
    assert parse_fault_at(args.fault_at) == spec.fault
    assert spec.simulator_config()["links"] == (SEA.link,)


@pytest.mark.parametrize("text", ["leak", "leak@", "leak@1.5", "nothing@0.3", "leak@x"])
def test_a_bad_fault_at_says_what_it_takes(text):
    with pytest.raises(ValueError, match="--fault-at"):
        parse_fault_at(text)


def test_the_trigger_injects_once_when_the_plan_reaches_its_share():
    injected: list[str] = []
    trigger = FaultTrigger(FaultDraw("leak", 0.4), injected.append)

    def snapshot(state: str, t: float):
        return SimpleNamespace(state=SimpleNamespace(value=state), plan_time_s=t, plan_duration_s=50.0)

    for s in (snapshot("approach", 30.0), snapshot("running", 10.0), snapshot("running", 19.9)):
        trigger.on_snapshot(s)
    assert injected == [] and trigger.injected_at_plan_s is None
    trigger.on_snapshot(snapshot("running", 20.1))
    trigger.on_snapshot(snapshot("running", 30.0))
    assert injected == ["auv:leak"] and trigger.injected_at_plan_s == 20.1
