"""Test-wide set-up: the simulator fixtures of tests/sitl and the loopback helpers of tests/
are shared with the hardware and mission tests, which fly the same built-in simulator."""

import sys
from pathlib import Path

# Appended, never prepended: tests/coralguide, tests/sitl ... have no __init__.py and
# would otherwise shadow the packages they test as namespace packages.
for folder in (Path(__file__).parent / "sitl", Path(__file__).parent):
    if str(folder) not in sys.path:
        sys.path.append(str(folder))


def pytest_addoption(parser) -> None:  # type: ignore[no-untyped-def]
    parser.addoption("--diff-report", action="store_true", default=False,
                     help="print the differential table (tests/sitl/differential): every step, both answers, the verdict")
