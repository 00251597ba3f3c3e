"""SICK LMS 2xx protocol (docs/devices.md): CRC, telegrams, streaming parser, 0xB0/0xC4, status,
configuration. Example telegrams are the complete ones printed in the SICK documents."""

import math
import struct

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from ptinav.devices.errors import ProtocolError
from ptinav.protocols import lms200 as lms

FUZZ = settings(
    max_examples=60, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow]
)

# Complete telegrams from the Quick manual (C.2–C.9) and the Telegram listing (§7.4, §7.16,
# Table 7-20), including their CRC bytes.
MANUAL = {
    "status request": "02 00 01 00 31 15 12",
    "type request": "02 00 01 00 3A 1E 12",
    "configuration read": "02 00 01 00 74 50 12",
    "installation mode": "02 00 0A 00 20 00 53 49 43 4B 5F 4C 4D 53 BE C5",
    "9600 baud": "02 00 02 00 20 42 52 08",
    "19200 baud": "02 00 02 00 20 41 51 08",
    "38400 baud": "02 00 02 00 20 40 50 08",
    "500 kbaud": "02 00 02 00 20 48 58 08",
    "variant 180/1": "02 00 05 00 3B B4 00 64 00 97 49",
    "variant 180/0.5": "02 00 05 00 3B B4 00 32 00 3B 1F",
    "variant 100/0.25": "02 00 05 00 3B 64 00 19 00 E7 72",
    "start continuous": "02 00 02 00 20 24 34 08",
    "stop continuous": "02 00 02 00 20 25 35 08",
    "request one scan": "02 00 02 00 30 01 31 18",
    "mode reply, address 0x81": "02 81 03 00 A0 00 10 36 1A",
    "mode reply, address 0x80": "02 80 03 00 A0 00 10 16 0A",
}


@pytest.mark.parametrize("name", MANUAL)
def test_crc_of_each_manual_telegram_equals_its_last_two_bytes(name):
    t = bytes.fromhex(MANUAL[name])
    assert lms.crc16(t[:-2]).to_bytes(2, "little") == t[-2:]


def test_request_builders_reproduce_the_manual_telegrams_byte_for_byte():
    got = {
        "status request": lms.status_request(),
        "type request": lms.type_request(),
        "configuration read": lms.config_read_request(),
        "installation mode": lms.installation_mode_request(),
        "9600 baud": lms.baud_request(9600),
        "19200 baud": lms.baud_request(19200),
        "38400 baud": lms.baud_request(38400),
        "500 kbaud": lms.baud_request(500000),
        "variant 180/1": lms.variant_request(180, 100),
        "variant 180/0.5": lms.variant_request(180, 50),
        "variant 100/0.25": lms.variant_request(100, 25),
        "start continuous": lms.continuous_all_request(),
        "stop continuous": lms.stop_continuous_request(),
        "request one scan": lms.request(0x30, b"\x01"),
        "mode reply, address 0x81": lms.reply(lms.CMD_MODE, b"\x00", address=0x81),
        "mode reply, address 0x80": lms.reply(lms.CMD_MODE, b"\x00"),
    }
    for name, telegram in got.items():
        assert telegram == bytes.fromhex(MANUAL[name]), name


def test_crc_follows_the_published_algorithm_step_by_step():
    # byte 0x02: register 0 shifts to 0, XOR (0x02 | 0x00 << 8) = 0x0002
    assert lms.crc16(b"\x02") == 0x0002
    # then 0x00: 0x0002 << 1 = 0x0004, XOR (0x00 | 0x02 << 8) = 0x0204
    assert lms.crc16(b"\x02\x00") == 0x0204
    # top bit set: 0x8100 -> (0x0100 << 1) ^ 0x8005 = 0x8205, XOR (0x00 | 0x00 << 8)
    assert lms.crc16(b"\x80\x00") == 0x8100
    assert lms.crc16(b"\x80\x00\x00") == 0x8205


def test_range_reflectivity_request_carries_start_and_stop_little_endian():
    t = lms.range_reflectivity_request(1, 181)
    assert t[:4] == bytes.fromhex("02 00 06 00")
    assert t[4:10] == bytes.fromhex("20 50 01 00 B5 00")


def test_build_telegram_limits_the_payload_to_812_bytes():
    assert len(lms.build_telegram(bytes(812))) == 4 + 812 + 2
    with pytest.raises(ValueError, match="payload"):
        lms.build_telegram(bytes(813))
    with pytest.raises(ValueError, match="variant|angle_deg"):
        lms.variant_request(180, 25)
    with pytest.raises(ValueError, match="baudrate"):
        lms.baud_request(57600)


# --- parser -------------------------------------------------------------------------------
def reply_frame(payload: bytes) -> bytes:
    return lms.build_telegram(payload, lms.HOST_ADDRESS)


def test_parser_fed_byte_by_byte_stamps_the_telegram_with_its_last_byte():
    frame = lms.reply(lms.CMD_STATUS, bytes(range(10)))
    p = lms.TelegramParser()
    events = []
    for i, b in enumerate(frame):
        events += p.feed(bytes((b,)), float(i))
    assert len(events) == 1
    t = events[0]
    assert t.command == lms.REPLY_STATUS and t.data == bytes(range(10)) and t.status == lms.STATUS_OK
    assert t.t_monotonic == len(frame) - 1
    assert p.counters.telegrams == 1 and p.counters.discarded_bytes == 0


def test_telegrams_completing_in_one_chunk_are_back_dated_by_the_bytes_after_them():
    a = lms.reply(lms.CMD_MODE, b"\x00")
    b = lms.reply(lms.CMD_TYPE, b"LMS200;30106")
    p = lms.TelegramParser(byte_time_s=10 / 500000)
    first, second = p.feed(a + b + b"\x00\x00", 5.0)
    assert second.t_monotonic == pytest.approx(5.0 - 2 * 20e-6)
    assert first.t_monotonic == pytest.approx(5.0 - (len(b) + 2) * 20e-6)
    # a later chunk never yields an earlier stamp
    (third,) = p.feed(a, 4.0)
    assert third.t_monotonic == second.t_monotonic


def test_parser_reports_ack_and_nak_in_stream_order():
    frame = lms.reply(lms.CMD_TYPE, b"LMS200;30106")
    events = lms.TelegramParser().feed(bytes((lms.NAK, lms.ACK)) + frame + bytes((lms.ACK,)), 1.0)
    kinds = [
        type(e).__name__ + (("-ack" if e.is_ack else "-nak") if isinstance(e, lms.Control) else "")
        for e in events
    ]
    assert kinds == ["Control-nak", "Control-ack", "Telegram", "Control-ack"]


def test_with_controls_off_ack_and_nak_bytes_are_stray_bytes():
    frame = lms.reply(lms.CMD_TYPE, b"LMS200;30106")
    p = lms.TelegramParser(controls=False)
    events = p.feed(bytes((lms.NAK, lms.ACK)) + frame + bytes((lms.ACK,)), 1.0)
    assert [type(e).__name__ for e in events] == ["Telegram"]
    c = p.counters
    assert (c.acks, c.naks, c.discarded_bytes) == (0, 0, 3)
    p.controls = True  # the driver sent a request: the answer counts
    (ack,) = p.feed(bytes((lms.ACK,)), 2.0)
    assert isinstance(ack, lms.Control) and ack.is_ack and p.counters.acks == 1


def test_parser_skips_garbage_and_counts_it():
    frame = lms.reply(lms.CMD_MODE, b"\x00")
    garbage = bytes((0x41, 0x00, 0x80, 0xFF))  # no STX, ACK or NAK in it
    p = lms.TelegramParser()
    events = p.feed(garbage + frame + garbage + frame, 0.0)
    assert [e.payload for e in events] == [frame[4:-2]] * 2
    assert p.counters.discarded_bytes == 2 * len(garbage)


def test_parser_rejects_a_bad_crc_and_still_finds_the_next_telegram():
    good = lms.reply(lms.CMD_MODE, b"\x00")
    bad = bytearray(lms.reply(lms.CMD_MODE, b"\x01"))
    bad[5] ^= 0x01
    p = lms.TelegramParser()
    events = p.feed(bytes(bad) + good, 0.0)
    assert [e.payload for e in events] == [good[4:-2]]
    assert p.counters.crc_errors == 1


def test_parser_rejects_lengths_beyond_812_as_framing_errors():
    good = lms.reply(lms.CMD_MODE, b"\x00")
    p = lms.TelegramParser()
    events = p.feed(bytes.fromhex("02 80 2D 03") + good, 0.0)  # length 813
    assert [e.payload for e in events] == [good[4:-2]]
    assert p.counters.framing_errors == 1


def test_expiring_a_stalled_candidate_recovers_a_telegram_that_started_inside_it():
    good = lms.reply(lms.CMD_MODE, b"\x00")
    p = lms.TelegramParser()
    # a header promising 100 bytes, then a complete telegram, then silence
    assert p.feed(bytes.fromhex("02 80 64 00") + good, 0.0) == []
    assert p.pending_since == 0.0 and p.pending_total == 106
    events = p.expire()
    assert [e.payload for e in events] == [good[4:-2]]
    assert p.counters.dropped_partial == 1 and p.pending_since is None


frames_st = st.lists(st.binary(min_size=1, max_size=40), min_size=1, max_size=8)


def split(data: bytes, cuts):
    cuts = sorted({c % (len(data) + 1) for c in cuts})
    out, prev = [], 0
    for c in cuts + [len(data)]:
        out.append(data[prev:c])
        prev = c
    return out


def run(parser, chunks):
    events = []
    for i, c in enumerate(chunks):
        events += parser.feed(c, float(i))
    return events + parser.flush()


@FUZZ
@given(
    frames_st,
    st.lists(st.binary(max_size=30), min_size=9, max_size=9),
    st.lists(st.integers(0, 10_000), max_size=12),
)
def test_every_valid_telegram_embedded_in_garbage_is_recovered(payloads, garbage, cuts):
    stream = b""
    for i, pl in enumerate(payloads):
        stream += garbage[i] + reply_frame(pl)
    stream += garbage[-1]
    p = lms.TelegramParser(controls=False)
    events = run(p, split(stream, cuts))
    assert [e.payload for e in events] == payloads
    assert p.pending_since is None


@FUZZ
@given(frames_st, st.data())
def test_every_corrupted_telegram_is_rejected_and_counted(payloads, data):
    frames = [bytearray(reply_frame(pl)) for pl in payloads]
    corrupt = data.draw(st.lists(st.booleans(), min_size=len(frames), max_size=len(frames)))
    for f, c in zip(frames, corrupt):
        if c:  # one bit flip behind the STX/address sync (which would only unframe it)
            pos = data.draw(st.integers(2, len(f) - 1))
            f[pos] ^= 1 << data.draw(st.integers(0, 7))
    p = lms.TelegramParser(controls=False)
    cuts = data.draw(st.lists(st.integers(0, 10_000), max_size=8))
    events = run(p, split(b"".join(map(bytes, frames)), cuts))
    assert [e.payload for e in events] == [pl for pl, c in zip(payloads, corrupt) if not c]
    c = p.counters
    assert c.crc_errors + c.framing_errors + c.dropped_partial >= sum(corrupt)


@FUZZ
@given(frames_st, st.integers(0, 10_000))
def test_a_truncated_stream_yields_the_complete_telegrams_and_counts_the_cut_one(payloads, at):
    frames = [reply_frame(pl) for pl in payloads]
    stream = b"".join(frames)
    at %= len(stream) + 1
    ends = np.cumsum([len(f) for f in frames])
    complete = int(np.sum(ends <= at))
    p = lms.TelegramParser(controls=False)
    events = run(p, [stream[:at]])
    assert [e.payload for e in events] == payloads[:complete]
    if at not in ends and at > 0:
        assert p.counters.dropped_partial >= 1


@FUZZ
@given(st.binary(max_size=2000), st.lists(st.integers(0, 10_000), max_size=10))
def test_random_bytes_never_break_the_parser_and_yield_only_crc_valid_telegrams(stream, cuts):
    p = lms.TelegramParser()
    events = run(p, split(stream, cuts))
    for e in events:
        if isinstance(e, lms.Telegram):
            assert e.to_bytes() in stream
    assert p.pending_since is None


# --- measured values ---------------------------------------------------------------------
def test_b0_data_decodes_count_word_units_and_flags_by_hand():
    # count 3 | units mm (bits 14-15 = 01) = 0x4003; values 1000, 8191 (no echo),
    # 300 with the dazzle flag (bit 15) = 0x812C
    data = bytes.fromhex("03 40 E8 03 FF 1F 2C 81")
    raw = lms.decode_b0(data)
    assert raw.codes.tolist() == [1000, 8191, 300]
    assert raw.flags.tolist() == [0, 0, 4]
    assert raw.units_mm is True and not raw.partial
    assert lms.encode_b0([1000, 8191, 300], [0, 0, 4]) == data


def test_b0_of_a_full_scan_has_count_word_0x40B5_and_round_trips():
    codes = np.arange(181, dtype=np.uint16) * 40
    data = lms.encode_b0(codes)
    assert data[:2] == bytes.fromhex("B5 40") and len(data) == 2 + 362
    raw = lms.decode_b0(data)
    assert np.array_equal(raw.codes, codes)


def test_b0_whose_count_disagrees_with_its_length_is_a_protocol_error():
    with pytest.raises(ProtocolError, match="0xB0"):
        lms.decode_b0(bytes.fromhex("05 40 E8 03"))


def test_c4_data_decodes_ranges_reflectivity_subrange_and_index_by_hand():
    # 3 ranges 1000, 300, 2000; reflectivity of values 2..3 = 17, 250; telegram index 9
    data = bytes.fromhex("03 00 E8 03 2C 01 D0 07 02 00 02 00 03 00 11 FA 09")
    raw = lms.decode_c4(data)
    assert raw.codes.tolist() == [1000, 300, 2000]
    assert raw.reflectivity.tolist() == [17, 250]
    assert (raw.reflectivity_start, raw.reflectivity_stop, raw.telegram_index) == (2, 3, 9)
    assert lms.encode_c4([1000, 300, 2000], [17, 250], start=2, stop=3, telegram_index=9) == data


def test_c4_with_an_inconsistent_subrange_is_a_protocol_error():
    with pytest.raises(ProtocolError, match="subrange"):
        lms.decode_c4(bytes.fromhex("03 00 E8 03 2C 01 D0 07 03 00 02 00 03 00 11 FA 09"))


def test_scan_marks_codes_from_8183_and_dazzle_invalid_and_never_uses_them_as_ranges():
    codes = np.full(181, 1500, dtype=np.uint16)
    codes[[0, 1, 2, 3]] = [8182, 8183, 8190, 8191]
    flags = np.zeros(181, dtype=np.uint8)
    flags[4] = lms.FLAG_DAZZLE
    raw = lms.decode_b0(lms.encode_b0(codes, flags))
    scan = lms.scan_from_raw(raw, 12.5)
    assert scan.t_monotonic == 12.5
    assert scan.valid[:5].tolist() == [True, False, False, False, False]
    assert scan.ranges_m[0] == pytest.approx(8.182)
    assert np.all(np.isnan(scan.ranges_m[1:5]))
    assert np.allclose(scan.ranges_m[5:], 1.5)
    assert scan.reflectivity is None


def test_scan_bearings_follow_rep103_with_index_0_rightmost():
    b = lms.bearings(180, 100)
    assert b.shape == (181,)
    assert b[0] == pytest.approx(-math.pi / 2) and b[90] == pytest.approx(0.0)
    assert b[180] == pytest.approx(math.pi / 2)
    assert lms.bearings(100, 25)[0] == pytest.approx(math.radians(-50))
    assert lms.bearings(100, 25).shape == (401,)


def test_scan_of_the_wrong_size_or_a_partial_scan_is_rejected():
    raw = lms.decode_b0(lms.encode_b0(np.zeros(361, dtype=np.uint16)))
    with pytest.raises(ProtocolError, match="361"):
        lms.scan_from_raw(raw, 0.0)
    raw = lms.decode_b0(lms.encode_b0(np.zeros(181, dtype=np.uint16), partial=True))
    with pytest.raises(ProtocolError, match="partial"):
        lms.scan_from_raw(raw, 0.0)


def test_scan_places_c4_reflectivity_at_its_subrange_and_reads_cm_units():
    codes = np.full(181, 250, dtype=np.uint16)
    raw = lms.decode_c4(lms.encode_c4(codes, [7, 8, 9], start=10, stop=12))
    scan = lms.scan_from_raw(raw, 0.0, units_mm=False)
    assert np.allclose(scan.ranges_m, 2.5)  # 250 cm
    assert scan.reflectivity[9:12].tolist() == [7, 8, 9]
    assert scan.reflectivity.sum() == 24


def test_range_codes_mark_no_echo_and_beyond_scale():
    codes = lms.range_codes([np.nan, 0.0, -1.0, np.inf, 1.2346, 8.182, 8.183, 20.0])
    assert codes.tolist() == [8191, 8191, 8191, 8191, 1235, 8182, 8183, 8183]
    assert lms.range_codes([12.34], units_mm=False).tolist() == [1234]


# --- status and configuration -------------------------------------------------------------
def test_status_fields_sit_at_their_telegram_listing_offsets():
    st_ = lms.LmsStatus(
        operating_mode=0x24,
        scan_angle_deg=180,
        resolution_cdeg=50,
        baudrate=500000,
        units=1,
        measuring_mode=3,
    )
    b = st_.to_bytes()
    assert len(b) == 152
    assert b[7] == 0x24 and b[101] == 3 and b[121] == 1
    assert b[106:108] == bytes.fromhex("B4 00") and b[108:110] == bytes.fromhex("32 00")
    assert b[115:117] == bytes.fromhex("01 80")  # baud word 0x8001 = 500 kbaud
    back = lms.LmsStatus.from_bytes(b)
    assert (back.operating_mode, back.scan_angle_deg, back.resolution_cdeg, back.baudrate, back.units) == (
        0x24,
        180,
        50,
        500000,
        1,
    )
    with pytest.raises(ProtocolError, match="152"):
        lms.LmsStatus.from_bytes(b[:146])


def test_status_baud_words_decode_each_rate():
    for baud, word in lms.BAUD_WORDS.items():
        b = bytearray(152)
        b[115:117] = struct.pack("<H", word)
        assert lms.LmsStatus.from_bytes(bytes(b)).baudrate == baud


def test_configuration_round_trips_both_lengths_and_keeps_unknown_blocks():
    raw34 = bytes(range(34))
    cfg = lms.LmsConfig.from_bytes(raw34)
    assert cfg.blanking == 0x0100 and cfg.availability == 4 and cfg.units == 6
    assert cfg.to_bytes() == raw34
    mm = lms.LmsConfig.from_bytes(bytes(32)).__class__(units=1)
    assert mm.to_bytes()[6] == 1
    assert lms.LmsConfig.from_bytes(bytes(range(32))).to_bytes() == bytes(range(32))
    with pytest.raises(ProtocolError, match="configuration"):
        lms.LmsConfig.from_bytes(bytes(33))
    assert lms.config_write_request(cfg)[4] == lms.CMD_CONFIG_WRITE


def test_resynchronisation_never_runs_the_crc_over_a_false_start(monkeypatch):
    """Repeated headers announcing 812 bytes (02 80 2C 03 …) are false starts every 4
    bytes; each is checked from the running CRC in constant work, never by a pass over
    its 816 bytes (which made such a stream parse below the line rate). Telegrams among
    them are still found, CRC-checked the same way."""
    good = lms.reply(0x31, bytes(range(40)))
    stream = bytes.fromhex("02802c03") * 600 + good + bytes.fromhex("02802c03") * 300 + good
    expected = lms.TelegramParser()
    want = [e.payload for e in expected.feed(stream, 1.0) + expected.flush() if isinstance(e, lms.Telegram)]

    def no_pass(data):
        raise AssertionError("a pass of the CRC over a candidate's bytes")

    monkeypatch.setattr(lms, "crc16", no_pass)
    parser = lms.TelegramParser()
    events = []
    for i in range(0, len(stream), 333):
        events += parser.feed(stream[i : i + 333], 1.0)
    events += parser.flush()
    got = [e.payload for e in events if isinstance(e, lms.Telegram)]
    assert got == want == [good[4:-2], good[4:-2]]
    assert parser.counters.crc_errors == expected.counters.crc_errors > 600


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.binary(min_size=0, max_size=3000), st.integers(1, 700))
def test_the_running_crc_agrees_with_the_published_algorithm_on_any_stream(noise, chunk):
    good = [lms.reply(0x31, bytes([k]) * (k + 1)) for k in range(3)]
    stream = noise[:1000] + good[0] + noise[1000:2000] + good[1] + noise[2000:] + good[2]
    parser = lms.TelegramParser()
    found = []
    for i in range(0, len(stream), chunk):
        found += [e for e in parser.feed(stream[i : i + chunk], 0.0) if isinstance(e, lms.Telegram)]
    found += [e for e in parser.flush() if isinstance(e, lms.Telegram)]
    # every telegram the parser delivers has a CRC that checks by the published algorithm,
    # and the three planted ones are all found
    for t in found:
        raw = t.to_bytes()
        assert lms.crc16(raw[:-2]) == (raw[-2] | raw[-1] << 8)
    payloads = [t.payload for t in found]
    assert all(g[4:-2] in payloads for g in good)
