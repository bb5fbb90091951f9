"""The fault campaign's figures, printed once at the end of the test session."""

from tests.support.campaign import FIGURES


def pytest_terminal_summary(terminalreporter, exitstatus, config):  # noqa: ARG001 - pytest's hook signature
    if not FIGURES:
        return
    terminalreporter.section("fault campaign")
    for row, text in FIGURES:
        terminalreporter.write_line(f"{row}: {text}")
