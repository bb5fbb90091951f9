"""Test-wide set-up: options, the fault campaign's figures across xdist workers, the flights'
xdist group. The helpers several rooms share are a package, ``tests.support`` (the repository
root is on the path: pyproject's ``pythonpath``)."""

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
    """The README's test command runs the tests not marked ``wall_clock`` on two workers, then the
    ``wall_clock`` ones in one process (docs/testing.md: beside any CPU-bound test on this 2-core
    machine some missed their timing). Run with ``-n`` over everything, every ``wall_clock`` test
    is in one xdist group, so that one worker flies them one after the other, handed out first
    (the longest part), while the other runs everything else. In one process the order is
    pytest's own."""
    for item in items:
        if item.get_closest_marker("wall_clock") is not None:
            item.add_marker(pytest.mark.xdist_group(WALL_CLOCK))
    if not hasattr(config, "workerinput"):
        return
    items.sort(key=lambda item: item.get_closest_marker("wall_clock") is None)  # stable: each module keeps its order

