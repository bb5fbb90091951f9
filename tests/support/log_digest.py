"""A run log (MCAP) per topic: how many messages, and one digest of their log times and bytes in
order, so that two flights can be compared topic by topic (the same seed, the same bytes)."""

from __future__ import annotations

import hashlib
from collections import defaultdict
from pathlib import Path

from mcap.reader import make_reader


def topic_digests(log: Path) -> dict[str, tuple[int, str]]:
    """{topic: (message count, SHA-256 of every message's log time and data in file order)}."""
    digests: dict[str, "hashlib._Hash"] = defaultdict(hashlib.sha256)
    counts: dict[str, int] = defaultdict(int)
    with Path(log).open("rb") as f:
        for _schema, channel, message in make_reader(f).iter_messages(log_time_order=False):
            digests[channel.topic].update(message.log_time.to_bytes(8, "little") + message.data)
            counts[channel.topic] += 1
    return {topic: (counts[topic], digest.hexdigest()) for topic, digest in digests.items()}
