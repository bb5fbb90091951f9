"""Impaired links of the simulator: the spec, the model's figures, and a vehicle behind one."""

from __future__ import annotations

import pytest
from hypothesis import given, settings, strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from sitl.mavlink.endpoint import Peer, SigningConfig
from sitl.mavlink.impairment import ImpairedEndpoint, LinkImpairment, parse_impairment, parse_links, split_frames
from stepped_sim import SteppedSim

pytestmark = [pytest.mark.timeout(120), pytest.mark.flight]
PEER = Peer("udp", ("127.0.0.1", 1))


class _Wire:
    """An endpoint whose traffic the test sees: ``incoming`` is read by ``receive``, ``sent`` collects ``send``."""

    port = 1
    client_url = "udpout:127.0.0.1:1"

    def __init__(self) -> None:
        self.incoming: list[mavlink2.MAVLink_message] = []
        self.sent: list[tuple[float, bytes]] = []
        self.now = 0.0

    def peers(self):
        return [PEER]

    def receive(self):
        got, self.incoming = self.incoming, []
        return [(PEER, m) for m in got]

    def send(self, packet: bytes) -> None:
        self.sent.append((self.now, packet))

    def set_signing(self, config) -> None:
        pass

    def close(self) -> None:
        pass


def _heartbeat(mav: mavlink2.MAVLink) -> bytes:
    packet = mavlink2.MAVLink_heartbeat_message(12, 3, 0, 0, 4, 3).pack(mav)
    mav.seq = (mav.seq + 1) % 256  # as the simulator's channels number their packets
    return packet


def _through(impairment: LinkImpairment, packets: int, *, every_s: float = 0.01, seed: int = 1, drain_s: float = 5.0):
    """Send ``packets`` HEARTBEATs from the vehicle, one every ``every_s``, ticking the clock at 20 ms."""
    wire = _Wire()
    link = ImpairedEndpoint(wire, impairment, clock=lambda: wire.now, seed=seed)
    mav = mavlink2.MAVLink(None, 1, 1)
    for i in range(packets):
        wire.now = i * every_s
        link.send(_heartbeat(mav))
        link.receive()
    end = wire.now + drain_s
    while wire.now < end:
        wire.now += 0.02
        link.receive()
    return link, wire


def _frames(wire: _Wire) -> list[tuple[float, bytes]]:
    return [(t, f) for t, packet in wire.sent for f in split_frames(packet)]


def test_the_spec_of_the_issue_parses_with_units_and_percentages():
    imp = parse_impairment("loss=0.2,delay=0.1,jitter=0.05,dup=0.01,reorder=0.01,corrupt=0.001,rate=57600")
    assert (imp.loss, imp.delay_s, imp.jitter_s, imp.dup, imp.reorder, imp.corrupt, imp.rate_baud) == (0.2, 0.1, 0.05, 0.01, 0.01, 0.001, 57600)
    assert imp.bytes_per_s == 5760
    assert parse_impairment("loss=20%,delay=100ms,jitter=50ms,rate=57.6k") == LinkImpairment(0.2, 0.1, 0.05, rate_baud=57600)
    assert "loss 20%" in imp.describe() and "5760 B/s" in imp.describe()


@pytest.mark.parametrize("text, words", [
    ("loss=2", "between 0 and 1"), ("lose=0.2", "KEY=VALUE"), ("delay=fast", "not a number"),
    ("delay=0.05,jitter=0.1", "below 0"), ("loss=0.1,loss=0.2", "twice"), ("rate=0", "positive baud"), ("loss=5ms", "no time unit"),
])
def test_a_bad_spec_names_the_option_and_the_fix(text, words):
    with pytest.raises(ValueError, match="--link") as info:
        parse_impairment(text)
    assert words in str(info.value)


def test_links_for_both_vehicles_and_one_of_them():
    links = parse_links(["loss=0.1", "auv:delay=0.2"])
    assert links["asv"] == LinkImpairment(loss=0.1) and links["auv"] == LinkImpairment(delay_s=0.2)
    assert parse_links(["asv:rate=57600"]).keys() == {"asv"}
    with pytest.raises(ValueError, match="vehicle 'rov'"):
        parse_links(["rov:loss=0.1"])
    with pytest.raises(ValueError, match="given twice"):
        parse_links(["auv:loss=0.1", "auv:delay=0.1"])


@given(st.lists(st.tuples(st.integers(1, 255), st.binary(min_size=0, max_size=40), st.booleans()), min_size=1, max_size=20))
@settings(max_examples=200, deadline=None)
def test_split_frames_gives_back_every_frame_packed_together(specs):
    frames = []
    signed = mavlink2.MAVLink(None, 1, 1)
    signed.signing.secret_key, signed.signing.sign_outgoing = bytes(32), True
    for sysid, text, sign in specs:
        mav = signed if sign else mavlink2.MAVLink(None, sysid, 1)
        frames.append(mavlink2.MAVLink_statustext_message(4, text.hex()[:50].encode()).pack(mav))
    assert split_frames(b"".join(frames)) == frames


def test_loss_and_duplication_match_their_probabilities_and_the_seed_fixes_them():
    link, wire = _through(LinkImpairment(loss=0.2, dup=0.05), 4000)
    st_down = link.stats["down"]
    assert 0.18 <= st_down.lost / st_down.packets <= 0.22
    assert 0.04 <= st_down.duplicated / (st_down.packets - st_down.lost) <= 0.06
    assert len(_frames(wire)) == st_down.delivered == st_down.packets - st_down.lost + st_down.duplicated
    again, wire2 = _through(LinkImpairment(loss=0.2, dup=0.05), 4000)
    assert wire2.sent == wire.sent, "the same seed gives the same link"
    _, other = _through(LinkImpairment(loss=0.2, dup=0.05), 4000, seed=2)
    assert other.sent != wire.sent


def test_delay_and_jitter_keep_the_order_and_bound_the_latency():
    link, wire = _through(LinkImpairment(delay_s=0.1, jitter_s=0.05), 500, every_s=0.05)
    parser = mavlink2.MAVLink(None, 0, 0)
    seqs, latencies = [], []
    for t, frame in _frames(wire):
        msg = parser.decode(bytearray(frame))
        seqs.append(msg.get_seq())
        latencies.append(t - (len(seqs) - 1) * 0.05)
    assert seqs == [i % 256 for i in range(500)], "a radio keeps its packets in order"
    assert min(latencies) >= 0.05 - 1e-9 and max(latencies) <= 0.15 + 0.02 + 1e-9  # one 20 ms tick of release
    assert max(latencies) - min(latencies) > 0.05, "the latency varies"


def test_reordering_lets_later_packets_overtake():
    _, wire = _through(LinkImpairment(delay_s=0.05, reorder=0.1), 1000, every_s=0.01)
    parser = mavlink2.MAVLink(None, 0, 0)
    seqs = [parser.decode(bytearray(f)).get_seq() for _, f in _frames(wire)]
    inversions = sum(1 for a, b in zip(seqs, seqs[1:]) if (b - a) % 256 > 128)
    assert 50 <= inversions <= 150


def test_the_bandwidth_cap_carries_its_rate_and_drops_what_overflows_its_buffer():
    # 100 HEARTBEATs (21 bytes) a second = 2100 B/s into a 9600 baud (960 B/s) radio for 20 s
    link, wire = _through(LinkImpairment(rate_baud=9600, buffer_s=0.5), 2000, every_s=0.01, drain_s=2.0)
    st_down = link.stats["down"]
    throughput = st_down.delivered_bytes / 20.0
    assert 0.9 * 960 <= throughput <= 960 * 1.05
    assert st_down.overflowed > 0.4 * st_down.packets, "more than half cannot fit"
    assert st_down.max_backlog_s <= 0.5 + 0.03, "no packet waits longer than the buffer holds"
    # within the cap nothing is dropped and the backlog stays small
    link, _ = _through(LinkImpairment(rate_baud=57600), 2000, every_s=0.01)
    assert link.stats["down"].overflowed == 0 and link.stats["down"].max_backlog_s < 0.01


def test_corrupted_packets_fail_the_receivers_crc():
    _, wire = _through(LinkImpairment(corrupt=0.5), 400)
    parser = mavlink2.MAVLink(None, 0, 0)
    parser.robust_parsing = True
    good = bad = 0
    for _, packet in wire.sent:
        for msg in parser.parse_buffer(packet) or []:
            if msg.get_type() == "BAD_DATA":
                bad += 1
            else:
                good += 1
    assert 150 <= good <= 250 and bad >= 150


def test_inbound_packets_are_impaired_too_and_corrupted_ones_never_arrive():
    wire = _Wire()
    link = ImpairedEndpoint(wire, LinkImpairment(loss=0.3, corrupt=0.2, delay_s=0.1), clock=lambda: wire.now, seed=3)
    link.set_signing(SigningConfig())
    mav = mavlink2.MAVLink(None, 255, 190)
    arrived = []
    for i in range(2000):
        wire.now = i * 0.01
        msg = mavlink2.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3)
        msg.pack(mav)
        wire.incoming.append(msg)
        for _, msg in link.receive():
            arrived.append((wire.now, msg))
    wire.now += 0.2
    arrived += [(wire.now, m) for _, m in link.receive()]
    up = link.stats["up"]
    assert 0.27 <= up.lost / up.packets <= 0.33
    assert len(arrived) == up.packets - up.lost - up.corrupted, "a flipped bit never gets past the CRC"
    assert all(t >= 0.1 - 1e-9 for t, _ in arrived[:1])


def test_a_vehicle_behind_a_lossy_link_loses_a_fifth_of_its_telemetry_each_way():
    with SteppedSim("open", fast_boot=True, links=("auv:loss=0.2,delay=0.1",)) as sim:
        sim.run(20.0)
        heartbeats = [m.get_seq() for _, m in sim.received["auv"]]
        assert heartbeats, "the ROV is heard"
        stats = sim.runner.link_stats()
        assert set(stats) == {"auv"}
        down = stats["auv"]["down"]
        assert 0.17 <= down["lost"] / down["packets"] <= 0.23
        assert stats["auv"]["up"]["packets"] >= 1, "the client's HEARTBEAT crossed the link"
        assert "loss 20%" in sim.runner.describe()[0] or "loss 20%" in sim.runner.describe()[1]
