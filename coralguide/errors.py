"""The one shape of every user-facing error of the planning core: where and why."""

from __future__ import annotations


class SourcedError(Exception):
    """An error in ``source`` (a file, or ``<built-in name>``) at ``field``, with the
    reason and what to change; the CLI prints it as one line and exits 2."""

    def __init__(self, source: str, field: str, reason: str) -> None:
        super().__init__(f"{source}: {field}: {reason}")
        self.source = source
        self.field = field
        self.reason = reason
