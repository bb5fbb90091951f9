"""Test-wide set-up: the simulator fixtures of tests/sitl and the loopback helpers of tests/
are shared with the hardware and mission tests, which fly the same built-in simulator."""

import sys
from pathlib import Path

import pytest

# Appended, never prepended: tests/coralguide, tests/sitl ... have no __init__.py and
# would otherwise shadow the packages they test as namespace packages.
for folder in (Path(__file__).parent / "sitl", Path(__file__).parent):
    if str(folder) not in sys.path:
        sys.path.append(str(folder))


def pytest_addoption(parser) -> None:  # type: ignore[no-untyped-def]
    parser.addoption("--diff-report", action="store_true", default=False,
                     help="print the differential table (tests/sitl/differential): every step, both answers, the verdict")


# The fault campaign's figures (tests/mission/campaign.py) are kept in the process that ran
# the test. Run in parallel (pytest-xdist), each worker hands its figures to the controller,
# which prints the "fault campaign" section that tests/mission/conftest.py prints otherwise.
_WORKER_FIGURES: list[tuple[str, str]] = []


def pytest_sessionfinish(session, exitstatus) -> None:  # type: ignore[no-untyped-def]  # noqa: ARG001
    workeroutput = getattr(session.config, "workeroutput", None)
    campaign = sys.modules.get("campaign")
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


ONE_AT_A_TIME = "one_at_a_time"  # the xdist group of the tests that each keep several cores busy


def pytest_collection_modifyitems(config, items) -> None:  # type: ignore[no-untyped-def]
    """Run in parallel (pytest-xdist, ``-n``, ``--dist loadgroup``): the tests that each keep
    several cores busy (a real ArduPilot SITL pair and its bridge, a sweep's process pool) share
    the xdist group ``ONE_AT_A_TIME``, so that one worker runs them one after the other while the
    others fly the built-in simulator; and the longest work is handed out first (that group, then
    the modules by the time bound they declare, ``pytest.mark.timeout``, longest first, each in
    its own order), so that no long test is left for the end. In one process the order is
    pytest's own."""
    for item in items:
        if item.get_closest_marker("real_sitl") is not None:
            item.add_marker(pytest.mark.xdist_group(ONE_AT_A_TIME))
    if not getattr(config.option, "numprocesses", None) and not hasattr(config, "workerinput"):
        return

    def weight(item) -> tuple[int, float]:  # type: ignore[no-untyped-def]
        bound = item.get_closest_marker("timeout")
        declared_s = float(bound.args[0]) if bound is not None and bound.args else 0.0
        group = item.get_closest_marker("xdist_group")
        return (0 if group is not None and group.args == (ONE_AT_A_TIME,) else 1, -declared_s)

    items.sort(key=weight)  # stable: each module keeps its order
