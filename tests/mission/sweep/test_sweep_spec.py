"""The sweep's draws: deterministic per seed, within the asked current, replayed by `coralguide demo`."""

import math
import shlex

from hypothesis import given, settings, strategies as st

from coralguide.cli import build_parser
from coralguide.cli_parsers import parse_current, parse_variation
from mission.sweep.spec import SweepOptions, draw_run, draw_runs

OPTIONS = SweepOptions(scenarios=("open", "tank"), runs=12, seed0=100, current_max_m_s=0.3)


def test_runs_take_seeds_and_scenarios_in_turn_and_skip_the_done_ones():
    runs = draw_runs(OPTIONS, skip=[3, 5])
    assert [r.index for r in runs] == [i for i in range(12) if i not in (3, 5)]
    assert all(r.seed == 100 + r.index and r.scenario == ("open", "tank")[r.index % 2] for r in runs)
    assert {r.first for r in runs} == {"asv", "auv"}
    assert draw_runs(OPTIONS) == draw_runs(OPTIONS), "a run is decided by its seed alone"


@settings(max_examples=200, deadline=None)
@given(seed0=st.integers(0, 2**31), index=st.integers(0, 10_000), current_max=st.floats(0.0, 2.0))
def test_the_current_is_horizontal_and_within_the_maximum(seed0, index, current_max):
    spec = draw_run(SweepOptions(scenarios=("open",), runs=index + 1, seed0=seed0, current_max_m_s=current_max), index)
    n, e, d = spec.current_ned_m_s
    assert d == 0.0
    assert math.hypot(n, e) <= current_max + 1e-3  # rounded to mm/s


@settings(max_examples=50, deadline=None)
@given(index=st.integers(0, 5000), variation=st.sampled_from([None, (0.05, 60.0)]))
def test_the_replay_command_is_a_demo_of_the_same_run(index, variation):
    spec = draw_run(SweepOptions(scenarios=("bop", "tank"), runs=index + 1, current_variation=variation, speedup=7.5, clock="wall"), index)
    virtual = draw_run(SweepOptions(scenarios=("bop", "tank"), runs=index + 1, current_variation=variation), index)
    assert build_parser().parse_args(shlex.split(virtual.replay_command())[1:]).clock == "virtual"
    assert virtual.simulator_config()["speedup"] == 1.0, "a virtual clock: one simulated second per second of the flight"
    words = shlex.split(spec.replay_command())
    assert words[:2] == ["coralguide", "demo"]
    args = build_parser().parse_args(words[1:])
    assert (args.scenario, args.seed, args.first, args.sim_seed, args.speedup) == (spec.scenario, spec.seed, spec.first, spec.seed, 7.5)
    assert parse_current(args.current) == spec.current_ned_m_s
    assert parse_variation(args.current_variation) == variation
    assert spec.simulator_config() == {"speedup": 7.5, "current_ned": spec.current_ned_m_s, "current_variation": variation, "seed": spec.seed}


class _Started(Exception):
    pass


def test_demo_starts_the_simulator_the_run_had(tmp_path):
    """`coralguide demo` with the replay command's options asks for the run's very simulator."""
    from mission.cli import cmd_demo

    spec = draw_run(SweepOptions(scenarios=("tank",), runs=3, seed0=40, current_variation=(0.05, 60.0)), 2)
    asked = []

    def start_simulator(scenario, seed, config, **_wiring):
        asked.append((scenario, seed, config))
        raise _Started

    args = build_parser().parse_args(shlex.split(spec.replay_command())[1:] + ["--log", str(tmp_path / "run.mcap")])
    try:
        cmd_demo(args, start_simulator)
    except _Started:
        pass
    assert asked == [(spec.scenario, spec.seed, spec.simulator_config())]
