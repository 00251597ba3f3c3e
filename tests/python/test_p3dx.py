"""Pioneer P3-DX / ARCOS protocol (P3OM ch. 6, docs/devices.md): checksum, command packets, SIP, encoder
packet, SYNC2 reply, odometry unwrapping and the streaming parser."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from ptinav.devices.errors import ProtocolError
from ptinav.devices.p3dx import P3DX, VelocityLimits
from ptinav.protocols import arcos as ar

FUZZ = settings(
    max_examples=60, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow]
)


def test_sync_packets_are_the_documented_bytes():
    assert ar.command(ar.SYNC0) == bytes.fromhex("FA FB 03 00 00 00")
    assert ar.command(ar.SYNC1) == bytes.fromhex("FA FB 03 01 00 01")
    assert ar.command(ar.SYNC2) == bytes.fromhex("FA FB 03 02 00 02")


def test_stop_and_emergency_stop_are_argument_less_commands_29_and_55():
    assert ar.command(ar.STOP) == bytes.fromhex("FA FB 03 1D 00 1D")
    assert ar.command(ar.ESTOP) == bytes.fromhex("FA FB 03 37 00 37")


def test_checksum_sums_big_endian_pairs_and_xors_an_odd_last_byte():
    assert ar.checksum(bytes.fromhex("04 3B 01 00")) == 0x043B + 0x0100
    assert ar.checksum(bytes.fromhex("02 41 42")) == 0x0241 ^ 0x42
    # the sum wraps at 16 bits: 0xFFFF + 0x0002 = 0x0001
    assert ar.checksum(bytes.fromhex("FF FF 00 02")) == 0x0001


def test_integer_commands_carry_sign_in_the_argument_type():
    assert ar.command_int(ar.ENABLE, 1) == bytes.fromhex("FA FB 06 04 3B 01 00 05 3B")
    # VEL -200 mm/s: 0x1B then 200 = C8 00; checksum 0x0B1B + 0xC800 = 0xD31B
    assert ar.command_int(ar.VEL, -200) == bytes.fromhex("FA FB 06 0B 1B C8 00 D3 1B")
    # RVEL 30 deg/s: 0x153B + 0x1E00 = 0x333B
    assert ar.command_int(ar.RVEL, 30) == bytes.fromhex("FA FB 06 15 3B 1E 00 33 3B")
    assert ar.parse_int_argument(bytes.fromhex("0B 1B C8 00")) == -200
    assert ar.parse_int_argument(bytes.fromhex("0B")) is None
    with pytest.raises(ValueError, match="32767"):
        ar.command_int(ar.VEL, 40000)


def test_vel2_puts_the_left_wheel_in_the_high_byte():
    # left 300 mm/s = 15 · 20, right -100 mm/s = -5 · 20 = 0xFB; 0x203B + 0xFB0F wraps
    assert ar.vel2_command(300, -100) == bytes.fromhex("FA FB 06 20 3B FB 0F 1B 4A")
    assert ar.vel2_command(10_000, -10_000)[5:7] == bytes.fromhex("80 7F")  # saturates


def test_string_command_has_type_length_and_text():
    assert ar.command_str(99, b"hi")[3:7] == bytes.fromhex("63 2B 02") + b"h"


def test_sync2_reply_is_three_nul_terminated_strings():
    p = ar.build_sync2_reply("MyBot", "Pioneer", "p3dx-sh")
    assert p == b"\x02MyBot\x00Pioneer\x00p3dx-sh\x00"
    assert ar.sync2_strings(p) == ("MyBot", "Pioneer", "p3dx-sh")


# A standard SIP written out field by field (P3OM ch. 6 / ARIA processMotorPacket order).
SIP_HEX = (
    "33"  # moving
    "D2 04"  # XPOS 1234
    "FF 7F"  # YPOS 32767
    "00 04"  # THPOS 1024
    "FA 00"  # L VEL 250
    "06 FF"  # R VEL -250
    "7D"  # BATTERY 12.5 V
    "03"  # left stall + rear bumper bit 0
    "04"  # no right stall, front bumper bit 1
    "00 00"  # CONTROL
    "01 00"  # FLAGS: motors on
    "2D"  # COMPASS 45 · 2°
    "02"  # 2 sonar readings
    "00 F4 01"  # disc 0: 500 mm
    "07 B0 04"  # disc 7: 1200 mm
    "00 01 02 03 04"  # GRIP_STATE ANPORT ANALOG DIGIN DIGOUT
    "7D 00"  # BATTERYX10 12.5 V
    "00"  # charge state
    "71 FF"  # ROTVEL -143 = -14.3 °/s
    "00 00"  # FAULTFLAGS
)


def test_standard_sip_decodes_every_field_in_si_units():
    sip = ar.parse_sip(bytes.fromhex(SIP_HEX), 3.0)
    assert sip.t_monotonic == 3.0 and sip.moving
    assert (sip.x_raw, sip.y_raw) == (1234, 32767)
    assert sip.x_m == pytest.approx(1.234) and sip.y_m == pytest.approx(32.767)
    assert sip.theta_rad == pytest.approx(1024 * 0.001534)
    assert (sip.v_left_mps, sip.v_right_mps) == (pytest.approx(0.25), pytest.approx(-0.25))
    assert sip.battery_v == pytest.approx(12.5)
    assert sip.stall_left and not sip.stall_right
    assert (sip.bumpers_rear, sip.bumpers_front) == (1, 2)
    assert sip.motors_enabled and sip.compass_deg == 90.0
    assert sip.sonar == ((0, pytest.approx(0.5)), (7, pytest.approx(1.2)))
    assert (sip.grip_state, sip.anport, sip.analog, sip.digin, sip.digout) == (0, 1, 2, 3, 4)
    assert sip.battery_x10_v == pytest.approx(12.5) and sip.charge_state == 0
    assert sip.rot_vel_radps == pytest.approx(math.radians(-14.3))
    assert sip.fault_flags == 0 and sip.extra == b""


def test_building_the_decoded_sip_gives_back_the_same_bytes():
    payload = bytes.fromhex(SIP_HEX)
    assert ar.build_sip(ar.parse_sip(payload)) == payload


def test_sip_without_the_optional_tail_decodes_its_mandatory_part():
    payload = bytes.fromhex(SIP_HEX)[:26]  # up to the end of the sonar block
    sip = ar.parse_sip(payload)
    assert sip.sonar[1][0] == 7 and sip.grip_state is None and sip.rot_vel_radps is None


def test_position_uses_15_bits_and_short_sips_are_protocol_errors():
    payload = bytearray.fromhex(SIP_HEX)
    payload[1:3] = bytes.fromhex("01 80")  # bit 15 set: ignored
    assert ar.parse_sip(bytes(payload)).x_raw == 1
    with pytest.raises(ProtocolError, match="sonar"):
        ar.parse_sip(bytes.fromhex(SIP_HEX)[:22])
    with pytest.raises(ProtocolError, match="at least"):
        ar.parse_sip(bytes.fromhex("32 00 00"))
    with pytest.raises(ProtocolError, match="not a standard SIP"):
        ar.parse_sip(bytes.fromhex("90 00 00"))


def test_odometry_unwraps_the_15_bit_position_counter():
    p = ar.P3DXParams()
    base = bytearray.fromhex(SIP_HEX)
    odo = ar.Odometry()
    for raw in (32760, 10, 32700):  # +18 counts across the wrap, then -78
        base[1:3] = raw.to_bytes(2, "little")
        odo.update(ar.parse_sip(bytes(base)), p)
    assert odo.x_m == pytest.approx((32760 + 18 - 78) / 1000.0)


def test_encoder_packet_is_two_little_endian_int32():
    payload = ar.build_encoder_packet(-1, 2**31 - 1)
    assert payload == bytes.fromhex("90 FF FF FF FF FF FF FF 7F")
    assert ar.parse_encoder_packet(payload) == (-1, 2**31 - 1)
    with pytest.raises(ProtocolError):
        ar.parse_encoder_packet(payload[:5])


def test_encoder_increment_survives_the_32_bit_wrap():
    assert ar.encoder_increment(2**31 - 10, -(2**31) + 5) == 15
    assert ar.encoder_increment(5, -7) == -12


def test_parameters_and_limits_are_validated():
    with pytest.raises(ValueError, match="ticks_per_m"):
        ar.P3DXParams(ticks_per_m=0.0)
    with pytest.raises(ValueError, match="max_v_mps"):
        VelocityLimits(max_v_mps=-1.0, max_omega_radps=1.0)
    with pytest.raises(ValueError, match="limits"):
        P3DX("/dev/null", limits=(0.5, 1.0))
    with pytest.raises(TypeError):
        P3DX("/dev/null")  # the limits are required


# --- parser -------------------------------------------------------------------------------
payloads_st = st.lists(st.binary(min_size=1, max_size=60), min_size=1, max_size=8)


def run(chunks):
    p = ar.ArcosParser()
    out = []
    for i, c in enumerate(chunks):
        out += p.feed(c, float(i))
    return p, out + p.flush()


def split(data, cuts):
    cuts = sorted({c % (len(data) + 1) for c in cuts})
    return [data[a:b] for a, b in zip([0] + cuts, cuts + [len(data)])]


def test_parser_finds_a_packet_fed_byte_by_byte_with_the_last_byte_time():
    pkt = ar.build_packet(bytes.fromhex(SIP_HEX))
    p, out = run([bytes((b,)) for b in pkt])
    assert len(out) == 1 and out[0].payload == bytes.fromhex(SIP_HEX)
    assert out[0].t_monotonic == len(pkt) - 1


@FUZZ
@given(
    payloads_st,
    st.lists(st.binary(max_size=30), min_size=9, max_size=9),
    st.lists(st.integers(0, 5000), max_size=10),
)
def test_every_valid_packet_embedded_in_garbage_is_recovered(payloads, garbage, cuts):
    stream = b"".join(g + ar.build_packet(pl) for g, pl in zip(garbage, payloads)) + garbage[-1]
    _, out = run(split(stream, cuts))
    assert [o.payload for o in out] == payloads


@FUZZ
@given(payloads_st, st.data())
def test_every_corrupted_packet_is_rejected_and_counted(payloads, data):
    frames = [bytearray(ar.build_packet(pl)) for pl in payloads]
    bad = data.draw(st.lists(st.booleans(), min_size=len(frames), max_size=len(frames)))
    for f, b in zip(frames, bad):
        if b:  # one bit flip behind the FA FB sync
            f[data.draw(st.integers(2, len(f) - 1))] ^= 1 << data.draw(st.integers(0, 7))
    p, out = run(split(b"".join(map(bytes, frames)), data.draw(st.lists(st.integers(0, 5000), max_size=6))))
    assert [o.payload for o in out] == [pl for pl, b in zip(payloads, bad) if not b]
    c = p.counters
    assert c.checksum_errors + c.framing_errors + c.dropped_partial >= sum(bad)


@FUZZ
@given(payloads_st, st.integers(0, 5000))
def test_a_truncated_stream_yields_the_complete_packets(payloads, at):
    frames = [ar.build_packet(pl) for pl in payloads]
    stream = b"".join(frames)
    at %= len(stream) + 1
    ends = np.cumsum([len(f) for f in frames])
    p, out = run([stream[:at]])
    assert [o.payload for o in out] == payloads[: int(np.sum(ends <= at))]
    if at not in ends and at > 0:
        assert p.counters.dropped_partial >= 1


@FUZZ
@given(st.binary(max_size=2000), st.lists(st.integers(0, 5000), max_size=10))
def test_random_bytes_never_break_the_parser(stream, cuts):
    p, out = run(split(stream, cuts))
    for o in out:
        assert ar.build_packet(o.payload) in stream
    assert p.pending_since is None
