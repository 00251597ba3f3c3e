"""Two-bit errors that each protocol's checksum cannot see, built from its blind spot, fed
to the drivers: the harmful ones (a gyro spike, an encoder jump, a range jump) are
rejected by the plausibility checks and counted by cause, and the dead reckoning built
from what is accepted stays close to the truth (docs/devices.md, "Corruption that passes
the checksum")."""

import math
import random
import struct

import numpy as np

from ptinav.devices.gyro import CrossbowVG700
from ptinav.devices.lms200 import LMS200
from ptinav.devices.p3dx import P3DX, VelocityLimits
from ptinav.protocols import arcos, lms200 as lms, vg700 as vg
from ptinav.protocols.arcos import Packet

# --- LMS 200: CRC blind spot (bit k of byte i with bit k+d of byte i+d) ---------------------


def test_the_lms_crc_misses_bit_k_of_byte_i_with_bit_k_plus_d_of_byte_i_plus_d():
    rng = random.Random(7)
    data = bytes(rng.randrange(256) for _ in range(120))
    crc = lms.crc16(data)
    for d in range(1, 8):
        for k in range(0, 8 - d):
            for i in range(0, len(data) - d - 1, 7):  # byte i+d not the last one covered
                b = bytearray(data)
                b[i] ^= 1 << k
                b[i + d] ^= 1 << (k + d)
                assert lms.crc16(b) == crc, (d, k, i)
    # and it does see most other pairs (the property is a blind spot, not blindness)
    seen = 0
    for _ in range(200):
        i, j = sorted(rng.sample(range(len(data)), 2))
        b = bytearray(data)
        b[i] ^= 1 << rng.randrange(8)
        b[j] ^= 1 << rng.randrange(8)
        seen += lms.crc16(b) != crc
    assert seen > 150


def wall_ranges(t):
    """A smooth scene (a wall 1.589 m ahead, the robot creeping toward it by 5 mm a scan) [m]."""
    beta = lms.bearings()
    return np.clip((1.589 - 0.005 * t) / np.maximum(np.cos(beta), 0.2), 0.1, 8.0)


def c4_telegram(ranges_m):
    codes = lms.range_codes(ranges_m)
    data = lms.encode_c4(codes, np.full(codes.size, 60))
    return lms.reply(lms.REPLY_RANGE_REFLECTIVITY & ~lms.REPLY_BIT, data)


def feed_lms(driver, telegrams):
    """Telegrams through the link parser into the driver; returns the link counters and
    the scans the driver delivers."""
    parser = lms.TelegramParser()
    scans = []
    for n, raw in enumerate(telegrams):
        for t in parser.feed(raw, 1.0 + n / 75.0):
            driver._take_scan(t)
        while driver._scans:
            scans.append(driver._scans.popleft())
    return parser.counters, scans


def test_a_range_jump_hidden_from_the_crc_is_rejected_as_implausible():
    frames = [c4_telegram(wall_ranges(n)) for n in range(40)]
    # value 90 (ahead) is 1.489 m at scan 20 ... flip bit 0 of its low byte and bit 1 of
    # its high byte: 1489 mm -> 2000 mm, the CRC unchanged
    clean = c4_telegram(wall_ranges(20))
    off = 5 + 2 + 2 * 90  # STX, address, length u16, command, count u16, then values
    assert struct.unpack_from("<H", clean, off)[0] == 1489
    bad = bytearray(clean)
    bad[off] ^= 1 << 0
    bad[off + 1] ^= 1 << 1
    assert struct.unpack_from("<H", bad, off)[0] == 2000
    assert lms.crc16(bad[:-2]) == lms.crc16(clean[:-2])
    # and two neighbouring values at once (d = 2: low bytes of values 100 and 101)
    off2 = 5 + 2 + 2 * 100
    bad2 = bytearray(c4_telegram(wall_ranges(30)))
    bad2[off2 + 1] ^= 1 << 2  # +1024 mm on value 100
    bad2[off2 + 3] ^= 1 << 4  # value 101's high byte, bit 4: +4096 mm
    frames[20], frames[30] = bytes(bad), bytes(bad2)
    driver = LMS200("/nonexistent/lms")
    link, scans = feed_lms(driver, frames)
    assert link.crc_errors == 0 and link.telegrams == 40  # the CRC let both through
    c = driver.counters
    assert c.implausible.range_jump == 2 and c.implausible.status == 0
    assert len(scans) == 38
    assert all(abs(s.ranges_m[90] - 2.0) > 0.3 and s.ranges_m[100] < 2.0 for s in scans)


def test_a_scan_with_an_error_status_is_rejected_and_counted():
    driver = LMS200("/nonexistent/lms")
    frames = [c4_telegram(wall_ranges(n)) for n in range(5)]
    bad = bytearray(frames[3])
    bad[-3] = lms.STATUS_OK | 0x03  # severity 3: error
    bad[-2:] = struct.pack("<H", lms.crc16(bad[:-2]))
    frames[3] = bytes(bad)
    _, scans = feed_lms(driver, frames)
    c = driver.counters
    assert c.implausible.status == 1 and c.status_errors == 1 and len(scans) == 4


def test_a_thin_object_that_really_appears_costs_one_scan_not_all_that_follow():
    check = lms.ScanPlausibility()
    causes = []
    for n in range(30):
        r = wall_ranges(n)
        if n >= 10:
            r[60] = 0.8  # a pole one beam wide comes into view and stays
        causes.append(check.check(r, lms.STATUS_OK))
    assert causes[10] == "range_jump" and causes.count("range_jump") == 1


# --- VG700M: 8-bit sum blind spot (two bit-7 flips) ---------------------------------------


def gyro_packet(rates_counts, timer):
    return vg.build_packet(
        vg.VgPacket("scaled", tuple(int(v) for v in rates_counts), (0, 0, 4096), 2000, timer & 0xFFFF)
    )


def test_gyro_spikes_hidden_from_the_checksum_are_rejected_and_the_heading_holds():
    rr = 200.0
    dt = 0.01
    n = 600
    t = np.arange(n) * dt
    true_dps = 150.0 * np.sin(2 * np.pi * t / 6.0)  # fast turns, both ways, within ±RR
    counts = vg.rate_counts(np.column_stack([np.zeros(n), np.zeros(n), true_dps]), rr)
    frames = [bytearray(gyro_packet(c, i)) for i, c in enumerate(counts)]
    flipped = []
    for i in range(25, n, 50):  # flip bit 7 of z's high byte and of the timer's high byte
        f = frames[i]
        assert vg.checksum(f[1:-1]) == f[-1]
        f[1 + 4] ^= 0x80
        f[1 + 14] ^= 0x80
        assert vg.checksum(f[1:-1]) == f[-1]  # the sum cannot see it
        flipped.append(i)
    driver = CrossbowVG700("/nonexistent/gyro", rate_range_dps=rr)
    parser = vg.VgPacketParser("scaled")
    samples = []
    for i, f in enumerate(frames):
        driver._take(parser.feed(bytes(f), float(t[i])))
        if i == n - 1:
            driver._take(parser.flush())
        while driver._samples:
            samples.append(driver._samples.popleft())
    assert parser.counters.checksum_errors == 0 and parser.counters.packets == n
    c = driver._parser.counters
    assert c.implausible_range + c.implausible_step == len(flipped)
    assert c.implausible_range > 0 and c.implausible_step > 0  # both causes occur here
    # the heading integrated from what was accepted (each rate over the time since the
    # sample before it, as the pose estimator does) stays within 0.1° of the truth; the
    # corrupted samples alone would have put it off by degrees
    assert len(samples) == n - len(flipped)
    ts = np.array([s.t_monotonic for s in samples])
    z = np.array([-math.degrees(s.rates_radps[2]) for s in samples])  # sensor z is down
    heading = float(np.sum(z[1:] * np.diff(ts)))
    truth = float(np.sum(true_dps[1:] * dt))
    bad = vg.rate_dps([vg.parse_packet(bytes(frames[i]), "scaled").rates[2] for i in flipped], rr)
    unchecked_err = np.abs(bad - true_dps[flipped]) * dt  # what each would have added [°]
    print(
        f"heading error {abs(heading - truth):.3f}°, unchecked {unchecked_err.min():.2f}° "
        f"to {unchecked_err.max():.2f}° per corrupted sample"
    )
    assert abs(heading - truth) < 0.1
    assert unchecked_err.min() > 1.0


def test_a_real_fast_change_of_rate_costs_one_gyro_sample():
    check = vg.RatePlausibility(200.0)
    out = [check.check((0.0, 0.0, w)) for w in [0.0] * 5 + [120.0] * 5]
    assert out == [None] * 5 + ["step"] + [None] * 4


# --- P3-DX: ARCOS 16-bit sum blind spot ------------------------------------------------------


def test_encoder_jumps_hidden_from_the_checksum_are_rejected_and_the_distance_holds():
    params = arcos.P3DXParams()
    k = params.ticks_per_m
    robot = P3DX("/nonexistent/robot", VelocityLimits(0.5, 1.0), params=params)
    v = 0.5  # m/s, 0.05 m per 100 ms cycle
    left = right = 3_000_000 - 40_000  # counts near a 2^15 boundary: bit 15 flips both ways
    payloads = []
    for i in range(120):
        left += int(v * 0.1 * k)
        right += int(v * 0.1 * k)
        payloads.append(bytearray(arcos.build_encoder_packet(left, right)))
    cases = []
    for i in (20, 50, 80):
        p = payloads[i]
        s0 = arcos.checksum(bytes(p))
        # bit 15 of each count: payload bytes 2 (left) and 6 (right) are the high bytes of
        # the sum's words (2,3) and (6,7); same position, so a pair of opposite flips and a
        # pair of equal flips (2 x 2^15 = 2^16) both leave the sum unchanged
        p[2] ^= 0x80
        p[6] ^= 0x80
        assert arcos.checksum(bytes(p)) == s0
        cases.append(i)
    readings = []
    for i, p in enumerate(payloads):
        robot._dispatch(Packet(bytes(p), 10.0 + 0.1 * i))
        while robot._encoder:
            readings.append(robot._encoder.popleft())
    assert robot.counters.implausible_encoder == len(cases)
    assert len(readings) == len(payloads) - len(cases)
    travel = sum(0.5 * (r.d_left_m + r.d_right_m) for r in readings)
    truth = (len(payloads) - 1) * v * 0.1
    assert abs(travel - truth) < 1e-3  # nothing lost: increments span the dropped packet
    assert max(max(abs(r.d_left_m), abs(r.d_right_m)) for r in readings) < 0.11
    # unchecked, each of them would have been a 0.256 m jump on both wheels
    jumps = [
        abs(
            arcos.parse_encoder_packet(bytes(payloads[i]))[0]
            - arcos.parse_encoder_packet(bytes(payloads[i - 1]))[0]
        )
        / k
        for i in cases
    ]
    assert min(jumps) > 0.2


def test_a_real_encoder_counter_reset_costs_one_packet():
    check = arcos.EncoderPlausibility(arcos.P3DXParams())
    refs = [
        check.check(c, c, 0.1 * i)
        for i, c in enumerate([1000, 2000, 3000, 500_000_000, 500_001_000, 500_002_000])
    ]
    assert refs[3] is None and check.rejected == 1
    assert refs[4] == (500_000_000, 500_000_000)  # counting goes on from the new origin
    assert refs[5] == (500_001_000, 500_001_000)
