"""Test-wide set-up: options, the fault campaign's figures across xdist workers, the flights'
xdist group. The helpers several rooms share are a package, ``tests.support`` (the repository
root is on the path: pyproject's ``pythonpath``)."""

import os
import sys

import pytest


def pytest_addoption(parser) -> None:  # type: ignore[no-untyped-def]
    parser.addoption("--diff-report", action="store_true", default=False,
                     help="print the differential table (tests/sitl/differential): every step, both answers, the verdict")


# The fault campaign's figures (tests/mission/campaign.py) are kept in the process that ran
# the test. Run in parallel (pytest-xdist), each worker hands its figures to the controller,
# which prints the "fault campaign" section that tests/mission/conftest.py prints otherwise.
_WORKER_FIGURES: list[tuple[str, str]] = []


def pytest_sessionfinish(session, exitstatus) -> None:  # type: ignore[no-untyped-def]  # noqa: ARG001
    workeroutput = getattr(session.config, "workeroutput", None)
    campaign = sys.modules.get("tests.support.campaign")
    if workeroutput is not None and campaign is not None:
        workeroutput["campaign_figures"] = [list(f) for f in campaign.FIGURES]


@pytest.hookimpl(optionalhook=True)
def pytest_testnodedown(node, error) -> None:  # type: ignore[no-untyped-def]  # noqa: ARG001 - xdist's hook
    _WORKER_FIGURES.extend((row, text) for row, text in getattr(node, "workeroutput", {}).get("campaign_figures", []))


def pytest_terminal_summary(terminalreporter, exitstatus, config) -> None:  # type: ignore[no-untyped-def]  # noqa: ARG001
    if not _WORKER_FIGURES:
        return
    terminalreporter.section("fault campaign")
    for row, text in _WORKER_FIGURES:
        terminalreporter.write_line(f"{row}: {text}")


WALL_CLOCK = "wall_clock"  # the xdist group of every test marked wall_clock


def pytest_collection_modifyitems(config, items) -> None:  # type: ignore[no-untyped-def]
    """Run in parallel (pytest-xdist, ``-n 2 --dist loadgroup``), every test paced by the wall
    clock (``wall_clock``: a simulator or the firmware at a speed-up over real sockets, judged on
    its timing) is in one xdist group, so that one worker flies them one after the other while
    the other runs everything else: the tests that fly nothing and the flights in virtual time
    or stepped by the test, which no load can change. Two wall-clock flights side by side on the
    2-core machine, under other load, missed their timing (test_e2e's arrival skew 1.1-1.5 s
    against its 1 s; the differential tests' stream rates against real SITL); a wall-clock flight
    beside one other test keeps it. The group is handed out first, being the longest part. In
    one process the order is pytest's own."""
    for item in items:
        if item.get_closest_marker("wall_clock") is not None:
            item.add_marker(pytest.mark.xdist_group(WALL_CLOCK))
    if not hasattr(config, "workerinput"):
        return
    items.sort(key=lambda item: item.get_closest_marker("wall_clock") is None)  # stable: each module keeps its order


NICE_BESIDE_WALL_CLOCK = 10


def pytest_runtest_setup(item) -> None:  # type: ignore[no-untyped-def]
    """Under xdist, a worker lowers its own priority (``nice`` 10, with every process it starts:
    the sweeps' pools, the CLI's children) before its first test that is not ``wall_clock``, so
    that the other worker's wall-clock flights (their simulators, firmware and MAVProxy, at nice 0)
    get the cores first: their outcome depends on timing, the rest's does not. The wall-clock
    group is handed out first, so its worker lowers its priority only once the group is done.
    Measured: with the sweeps' pools at equal priority beside them, a MAVProxy answer came after
    its 5 s and a UGPS flight's fixes, stamped when read, put its ROV on the tether's snag."""
    if "PYTEST_XDIST_WORKER" not in os.environ or item.get_closest_marker("wall_clock") is not None:
        return
    config = item.config
    if not getattr(config, "_coralguide_niced", False):
        os.nice(NICE_BESIDE_WALL_CLOCK)
        config._coralguide_niced = True
