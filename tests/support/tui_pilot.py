"""Helpers for driving the console with textual's pilot: the screen as text, bounded waits."""

from __future__ import annotations

import html
import re
import time
from typing import Callable

_TEXT = re.compile(r"<text[^>]*>(.*?)</text>", re.S)


def screen_text(app) -> str:
    """What the terminal shows now (every screen in the stack), as plain text from textual's
    own screenshot (the SVG it would save), spaces normalised."""
    svg = app.export_screenshot()
    text = "".join(html.unescape(part) for part in _TEXT.findall(svg))
    return re.sub(r"\s+", " ", text.replace("\xa0", " "))


async def wait_for(pilot, predicate: Callable[[], bool], timeout_s: float, what: str) -> None:
    """Let the app run until ``predicate()`` holds (wall-clock bounded, generous under load)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return
        await pilot.pause(0.1)
    raise AssertionError(f"timed out after {timeout_s:g} s waiting for {what}")


async def wait_for_text(pilot, app, needle: str, timeout_s: float) -> str:
    """Wait until ``needle`` is on the screen; the screen's text."""
    found = ""

    def shown() -> bool:
        nonlocal found
        found = screen_text(app)
        return needle in found
    await wait_for(pilot, shown, timeout_s, f"{needle!r} on the screen")
    return found
