"""The per-topic reader on files cut at any byte (hypothesis)."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from logs.reader import LogFileError, LogReader
from logs.recorder import RunRecorder

T0 = 1_765_780_000_000_000_000
TOPICS = ["/mission/state", "/mission/events"]


@pytest.fixture(scope="module")
def whole(tmp_path_factory) -> tuple[bytes, list[tuple[str, int]]]:
    path = tmp_path_factory.mktemp("reader") / "whole.mcap"
    written = []
    with RunRecorder.open(path, chunk_size=2000) as rec:  # small chunks: many cut points between them
        for i in range(300):
            rec.write_state({"seq": i}, T0 + i)
            written.append(("/mission/state", T0 + i))
            if i % 7 == 0:
                rec.write_event({"kind": "info", "text": str(i)}, T0 + i)
                written.append(("/mission/events", T0 + i))
            if i % 50 == 0:
                rec.flush()
    return path.read_bytes(), written


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(fraction=st.floats(0.0, 1.0))
def test_any_cut_reads_a_prefix_of_each_topic(whole, tmp_path: Path, fraction: float) -> None:
    data, written = whole
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * fraction)])
    try:
        reader = LogReader(cut)
    except LogFileError as exc:
        assert len(data) * fraction < 8 and "not an MCAP file" in str(exc)
        return
    with reader:
        got = [(m.topic, m.log_time_ns) for m in reader.messages(TOPICS)]
        for topic in TOPICS:
            mine = [t for name, t in got if name == topic]
            theirs = [t for name, t in written if name == topic]
            assert mine == theirs[: len(mine)]
        if fraction == 1.0:
            assert reader.complete and got == written
        if not reader.complete:
            assert any("cut short" in w for w in reader.warnings)


def test_the_whole_file_reads_everything(whole, tmp_path: Path) -> None:
    data, written = whole
    path = tmp_path / "w.mcap"
    path.write_bytes(data)
    with LogReader(path) as reader:
        assert [(m.topic, m.log_time_ns) for m in reader.messages(TOPICS)] == written
        assert reader.complete and not reader.warnings
