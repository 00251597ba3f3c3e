"""Crossbow VG700M protocol (VG700M User's Manual, docs/devices.md): commands, packets, checksum,
conversions, REP-103 axes, and the packet parser."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from ptinav.devices.errors import ProtocolError
from ptinav.devices.gyro import CrossbowVG700
from ptinav.protocols import vg700 as vg

FUZZ = settings(
    max_examples=60, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow]
)

# rates (100, -100, 0), accelerations (0, 0, 8191), temperature 1587, timer 0x1234
SCALED_HEX = "FF 00 64 FF 9C 00 00 00 00 00 00 1F FF 06 33 12 34 9C"


def test_scaled_packet_is_header_big_endian_fields_and_sum_mod_256():
    body = bytes.fromhex(SCALED_HEX)[1:-1]
    assert sum(body) % 256 == 0x9C  # 924 mod 256
    pkt = vg.VgPacket("scaled", (100, -100, 0), (0, 0, 8191), 1587, 0x1234)
    assert vg.build_packet(pkt) == bytes.fromhex(SCALED_HEX)
    assert vg.parse_packet(bytes.fromhex(SCALED_HEX), "scaled") == pkt
    assert len(vg.build_packet(pkt)) == vg.SCALED_LEN == 18


def test_angle_packet_puts_roll_and_pitch_first_and_is_22_bytes():
    pkt = vg.VgPacket("angle", (1, 2, 3), (4, 5, 6), 7, 8, angles=(-16384, 16383))
    data = vg.build_packet(pkt)
    assert len(data) == vg.ANGLE_LEN == 22
    assert data[1:5] == bytes.fromhex("C0 00 3F FF")
    assert vg.parse_packet(data, "angle") == pkt
    with pytest.raises(ProtocolError):
        vg.parse_packet(data[:18], "angle")


def test_manual_examples_serial_number_and_erection_rate_commands():
    # VGM §3.5.1: serial number 9911750 is sent as 00 97 3D C6; T<50> is 54 32
    assert vg.build_serial_packet(9911750) == bytes.fromhex("FF 00 97 3D C6 9A")
    assert vg.erection_rate_command(50) == bytes.fromhex("54 32")
    assert vg.zero_bias_command(0) == b"z\x00"


def test_conversions_follow_the_digital_output_formulas():
    # rate [°/s] = data · RR · 1.5 / (2^15 − 1): full scale 32767 is 1.5 RR
    assert vg.rate_dps(32767, 200.0) == pytest.approx(300.0)
    assert vg.rate_dps(-1000, 200.0) == pytest.approx(-1000 * 300.0 / 32767)
    assert vg.accel_g(32767, 4.0) == pytest.approx(6.0)
    assert vg.angle_deg(32767) == pytest.approx(180.0)
    assert vg.temperature_c(1587) == pytest.approx((1587 * 5 / 4096 - 1.375) * 44.44)
    assert vg.rate_counts([300.0, 1e6, -1e6], 200.0).tolist() == [32767, 32767, -32768]
    assert vg.temperature_counts(vg.temperature_c(1587)) == 1587


def test_forward_right_down_rates_become_rep103_forward_left_up():
    g = CrossbowVG700("/dev/null")  # no I/O until open()
    c = 1000
    s = g.sample_from_packet(vg.VgPacket("scaled", (c, c, c), (0, 0, 0), 1587, 0), 2.0)
    w = math.radians(vg.rate_dps(c, 200.0))
    # roll about x forward stays; pitch about y right and yaw about z down change sign
    assert s.rates_radps == pytest.approx([w, -w, -w])
    assert s.t_monotonic == 2.0 and s.temperature_c == pytest.approx(24.99, abs=0.01)


def test_driver_arguments_are_validated():
    with pytest.raises(ValueError, match="mode"):
        CrossbowVG700("/dev/null", mode="voltage")
    with pytest.raises(ValueError, match="R_body_sensor"):
        CrossbowVG700("/dev/null", R_body_sensor=np.ones((3, 3)))
    with pytest.raises(ValueError, match="rate_range_dps"):
        CrossbowVG700("/dev/null", rate_range_dps=0.0)


# --- parser -------------------------------------------------------------------------------
counts = st.integers(-32768, 32767)
packet_st = st.builds(
    lambda r, a, t, tm: vg.VgPacket("scaled", r, a, t, tm),
    st.tuples(counts, counts, counts),
    st.tuples(counts, counts, counts),
    st.integers(0, 4095),
    st.integers(0, 0xFFFF),
)
no_header = st.binary(max_size=25).map(lambda b: b.replace(b"\xff", b"\x00"))


def run(chunks, mode="scaled"):
    p = vg.VgPacketParser(mode)
    out = []
    for i, c in enumerate(chunks):
        out += p.feed(c, float(i))
    return p, [pkt for pkt, _ in out + p.flush()]


def test_back_to_back_packets_fed_byte_by_byte_are_all_found():
    pkts = [vg.VgPacket("scaled", (i, -i, 3 * i), (0, 0, 0), 1587, i) for i in range(5)]
    stream = b"".join(vg.build_packet(p) for p in pkts)
    _, out = run([bytes((b,)) for b in stream])
    assert out == pkts


def test_an_isolated_packet_between_garbage_is_not_trusted_out_of_sync():
    pkt = vg.VgPacket("scaled", (1, 2, 3), (4, 5, 6), 7, 8)
    p, out = run([b"\x10\x20" + vg.build_packet(pkt) + b"\x30\x40"])
    assert out == [] and p.counters.unconfirmed == 1


@FUZZ
@given(
    st.lists(st.lists(packet_st, min_size=2, max_size=4), min_size=1, max_size=4),
    st.lists(no_header, min_size=5, max_size=5),
    st.lists(st.integers(0, 3000), max_size=8),
)
def test_runs_of_packets_between_garbage_are_all_recovered(groups, garbage, cuts):
    stream = (
        b"".join(g + b"".join(vg.build_packet(p) for p in grp) for g, grp in zip(garbage, groups))
        + garbage[-1]
    )
    cuts = sorted({c % (len(stream) + 1) for c in cuts})
    chunks = [stream[a:b] for a, b in zip([0] + cuts, cuts + [len(stream)])]
    _, out = run(chunks)
    assert out == [p for grp in groups for p in grp]


@FUZZ
@given(st.lists(packet_st, min_size=1, max_size=10), st.data())
def test_every_corrupted_packet_is_rejected_and_counted(pkts, data):
    frames = [bytearray(vg.build_packet(p)) for p in pkts]
    bad = data.draw(st.lists(st.booleans(), min_size=len(frames), max_size=len(frames)))
    for f, b in zip(frames, bad):
        if b:  # one bit flip behind the header: an 8-bit sum always sees it
            f[data.draw(st.integers(1, len(f) - 1))] ^= 1 << data.draw(st.integers(0, 7))
    p, out = run([b"".join(map(bytes, frames))])
    assert out == [pk for pk, b in zip(pkts, bad) if not b]
    c = p.counters
    assert c.checksum_errors + c.unconfirmed + c.dropped_partial >= sum(bad)


@FUZZ
@given(st.binary(max_size=1500), st.lists(st.integers(0, 3000), max_size=10))
def test_random_bytes_never_break_the_parser(stream, cuts):
    cuts = sorted({c % (len(stream) + 1) for c in cuts})
    p, out = run([stream[a:b] for a, b in zip([0] + cuts, cuts + [len(stream)])])
    for pk in out:
        assert vg.build_packet(pk) in stream
    assert p.pending_since is None


# --- dating a steady stream (ptinav.devices.clock.SteadyRateClock) ----------------------

BYTE_S = 10.0 / 38400.0  # one byte at the VG700M's line rate
PACKET_BYTES = 18


def _reads(seed, n=800, period=0.01, pauses=(), host_stalls=0.03):
    """Packets sent every ``period`` (but not during the device's own ``pauses``, (start,
    length) in packets), and the reads of a busy host: it polls every 1–12 ms, and now and
    then it stalls for 0.1–0.5 s and then reads all that waited at once. Returns the send
    times and, per read, the arrival times the parser gives the read's packets."""
    rng = np.random.default_rng(seed)
    sent, t = [], 100.0
    for k in range(n):
        for start, length in pauses:
            if k == start:
                t += length * period
        sent.append(t)
        t += period
    sent = np.array(sent)
    reads, i, now = [], 0, sent[0]
    while i < n:
        now += 0.1 + 0.4 * rng.random() if rng.random() < host_stalls else 0.001 + 0.011 * rng.random()
        got = []
        while i < n and sent[i] + PACKET_BYTES * BYTE_S <= now:
            got.append(i)
            i += 1
        if got:
            reads.append((got, [now - (len(got) - 1 - j) * PACKET_BYTES * BYTE_S for j in range(len(got))]))
    return sent, reads


def _dated(reads, clock):
    out = {}
    for idx, arrivals in reads:
        for k, d in zip(idx, clock.date_read(arrivals)):
            out[k] = d
    return np.array([out[k] for k in sorted(out)])


@pytest.mark.parametrize("seed", range(1, 11))
def test_a_steady_stream_read_in_bursts_is_dated_on_its_send_grid(seed):
    from ptinav.devices.clock import SteadyRateClock

    sent, reads = _reads(seed)
    arrival = np.concatenate([np.array(a) for _, a in reads])
    dated = _dated(reads, SteadyRateClock())
    assert np.all(dated <= arrival) and np.all(np.diff(dated) > 0)
    assert (arrival - sent).max() > 0.09  # the host's stalls: dated on arrival, that late
    # once the period is known (from the first 50 packets on), every packet is dated
    # within 13 ms of when it was sent (a read's last packet arrives up to one poll late);
    # the last packets are left out: after them the stream ends, so the read that ends
    # a stall there has no fresh packet to date the others back from
    err = dated[100:-50] - (sent[100:-50] + PACKET_BYTES * BYTE_S)
    assert np.all(np.abs(err) < 0.013) and np.median(np.abs(err)) < 0.007


def test_a_device_that_really_pauses_is_dated_as_it_sends():
    from ptinav.devices.clock import SteadyRateClock

    # (a pause that ends in a stall of the host cannot be told from a longer stall: the
    # burst is dated back over it; here the host reads on time)
    sent, reads = _reads(seed=4, pauses=((300, 40), (500, 25)), host_stalls=0.0)
    dated = _dated(reads, SteadyRateClock())
    # the pauses stay in the dates: their gaps are 0.4 s and 0.25 s there too
    gaps = np.diff(dated)
    assert np.sum(gaps > 0.2) >= 2
    err = dated[100:-50] - (sent[100:-50] + PACKET_BYTES * BYTE_S)
    assert np.all(np.abs(err) < 0.013)


def test_steady_rate_clock_arguments_are_checked():
    from ptinav.devices.clock import SteadyRateClock

    with pytest.raises(ValueError, match="min_span"):
        SteadyRateClock(history=1)
    assert SteadyRateClock().date_read([]) == []
