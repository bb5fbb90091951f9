"""Packet loss from sequence numbers."""

from hypothesis import given, strategies as st

from hardware.link_stats import LinkStats


def test_gaps_are_losses_and_wrap_at_255():
    stats = LinkStats()
    for seq in [250, 251, 253, 254, 255, 0, 3]:
        stats.count_sequence(1, 1, seq)
    received, lost = stats.loss_of(1)
    assert received == 7 and lost == 1 + 2


def test_duplicates_and_late_packets_are_not_loss():
    stats = LinkStats()
    for seq in [10, 11, 11, 12, 9, 13]:
        stats.count_sequence(1, 1, seq)
    assert stats.loss_of(1) == (4, 0)


def test_senders_are_counted_apart():
    stats = LinkStats()
    for seq in [0, 1, 2]:
        stats.count_sequence(1, 1, seq)
        stats.count_sequence(1, 194, seq * 2)
        stats.count_sequence(7, 1, seq)
    assert stats.loss_of(1) == (6, 2)
    assert stats.loss_of(7) == (3, 0)


@given(st.lists(st.booleans(), min_size=1, max_size=600))
def test_loss_pattern_is_counted_exactly(dropped):
    stats = LinkStats()
    sent = list(range(len(dropped) + 1))
    stats.count_sequence(1, 1, 0)
    for seq, drop in zip(sent[1:], dropped):
        if not drop:
            stats.count_sequence(1, 1, seq % 256)
    # a run of 128+ lost packets in a row cannot be told from an old packet; keep runs short
    run = longest = 0
    for drop in dropped:
        run = run + 1 if drop else 0
        longest = max(longest, run)
    if longest < 127 and not dropped[-1]:
        received, lost = stats.loss_of(1)
        assert lost == sum(dropped)
        assert received == 1 + len(dropped) - sum(dropped)
