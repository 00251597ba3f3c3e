"""What third-party clients see of the emulators, byte for byte (docs/devices.md, "Scope of
the emulators"): SIP wheel speeds, ROTVEL and heading agreeing with the P3-DX's
DiffConvFactor, the CONFIGpac reply, the LMS models and their type strings, the LMS reset
and power-on message, mean-value and sub-range output, real-time indices.

The emulators' state machines are driven directly (no thread, no timing): requests go in
through ``on_bytes``, and what the device would send is taken from its output queue."""

import math
import struct

import numpy as np
import pytest

from ptinav import p3dx_geometry as geometry
from ptinav.emulators.p3dx import P3DXEmulator
from ptinav.protocols import arcos as ar, lms200 as lms
from ptinav.sim.robot import P3dxModel, P3dxParams
from ptinav.sim.terrain import Terrain


def sent(emu) -> bytes:
    """Everything the emulator has queued for output since the last call."""
    out = b"".join(chunk for chunk, _ in emu._out)
    emu._out.clear()
    return out


@pytest.fixture
def made():
    """Emulators built for a test (their pseudo-terminals are closed afterwards)."""
    emus = []

    def make(cls, *args, **kwargs):
        emu = cls(*args, **kwargs)
        emus.append(emu)
        return emu

    yield make
    for emu in emus:
        emu.link.close()


def connect(emu, now=0.0):
    """SYNC0, SYNC1, SYNC2, OPEN and ENABLE 1, as a client does; returns the SIP-free output."""
    for pkt in (
        ar.command(ar.SYNC0),
        ar.command(ar.SYNC1),
        ar.command(ar.SYNC2),
        ar.command(ar.OPEN),
        ar.command_int(ar.ENABLE, 1),
    ):
        emu.on_bytes(pkt, now)
    return sent(emu)


# --- P3-DX: one geometry, consistent SIPs ------------------------------------------------
def test_the_p3dx_geometry_is_defined_once_and_diffconvfactor_is_its_kinematic_track():
    assert geometry.KINEMATIC_TRACK_M == pytest.approx(2.0 / 5.6)  # 357 mm
    assert ar.P3DXParams().diff_conv_factor == geometry.DIFF_CONV_FACTOR == 0.0056
    p = P3dxParams()
    assert p.kinematic_track_m == geometry.KINEMATIC_TRACK_M
    assert p.track_width_m == geometry.TRACK_WIDTH_M
    assert p.wheel_diameter_m == ar.P3DXParams().wheel_diameter_m == geometry.WHEEL_DIAMETER_M
    assert geometry.diff_conv_factor(p.kinematic_track_m) == pytest.approx(0.0056)


def test_the_simulated_wheels_roll_apart_by_the_kinematic_track_per_radian():
    """Encoders agree with DiffConvFactor: turning in place by Δψ, the right wheel rolls
    Δψ · 0.357 m more than the left (it was Δψ · 0.33 m)."""
    p = P3dxParams(slip_noise_m_sqrt_m=0.0, gyro_noise_density=0.0, gyro_bias_std_rad_s=0.0)
    robot = P3dxModel(Terrain.flat((12.0, 6.0)), (6.0, 3.0), 0.0, p)
    yaw0 = robot.true_pose.yaw
    for _ in range(100):
        robot.step(0.0, 0.5, 0.02)
    turned = (robot.true_pose.yaw - yaw0) % (2 * math.pi)
    left, right = robot.encoder_ticks
    assert (right - left) / p.ticks_per_m == pytest.approx(turned * 2.0 / 5.6, abs=2e-5)


def test_world_sips_give_rotvel_equal_to_the_turn_rate_and_wheel_speeds_that_agree(tmp_path):
    """30°/s in place: ROTVEL 300 (0.1°/s units), L VEL −93, R VEL +93 mm/s, so that
    (R − L)/2 · 0.0056 is 29.8°/s, within the 1 mm/s step (0.32°/s). With the 0.33 m
    track the SIP said ±86 mm/s and ROTVEL 277 (27.7°/s)."""
    from ptinav.emulated_robot import EmulatedRobot
    from ptinav.sim.scenario import load_scenario

    world = EmulatedRobot(load_scenario("fig7"), tmp_path / "ports", tcp_port=None)
    try:
        world._publish(world.robot.true_pose, 0.0, math.radians(30.0), None)
        payload = ar.build_sip(world.p3dx._sip(world._state_source()), world.p3dx.params)
    finally:
        for emu in world.emulators:
            emu.link.close()
    assert payload[7:11] == bytes.fromhex("a3ff 5d00")  # L VEL −93, R VEL +93 (i16 LE)
    n_sonar = payload[19]
    rotvel_at = 20 + 3 * n_sonar + 5 + 2 + 1  # after sonar, 5 I/O bytes, BATTERYX10, CHARGESTATE
    assert payload[rotvel_at : rotvel_at + 2] == bytes.fromhex("2c01")  # ROTVEL 300
    sip = ar.parse_sip(payload)
    from_wheels = (sip.v_right_mps - sip.v_left_mps) * 1000.0 / 2.0 * 0.0056
    assert math.degrees(from_wheels) == pytest.approx(30.0, abs=0.33)
    assert math.degrees(sip.rot_vel_radps) == pytest.approx(30.0)


def test_emulator_rotvel_follows_the_state_turn_rate_and_the_heading(made):
    """The built-in model: after turning at 30°/s for 1 s, THPOS and ROTVEL agree."""
    emu = made(P3DXEmulator)
    connect(emu, 0.0)
    emu.on_bytes(ar.command_int(ar.RVEL, 30), 0.0)
    sent(emu)
    emu.on_tick(1.0)  # the SIP due at t = 1 s
    out = sent(emu)
    sip = ar.parse_sip(out[3 : 3 + out[2] - 2])
    assert sip.rot_vel_radps == pytest.approx(math.radians(30.0))
    assert sip.theta_rad == pytest.approx(math.radians(30.0), abs=0.0016)  # one angle unit
    assert math.degrees((sip.v_right_mps - sip.v_left_mps) / geometry.KINEMATIC_TRACK_M) == pytest.approx(
        30.0, abs=0.33
    )


# --- P3-DX: CONFIG → CONFIGpac -----------------------------------------------------------
def test_config_command_is_answered_with_a_configpac_byte_for_byte(made):
    """ARIA sends CONFIG (18) with argument 1 after SYNC2 and waits up to 1 s for 0x20."""
    emu = made(
        P3DXEmulator,
        name="ptinav",
        robot_type="Pioneer",
        subtype="p3dx-sh",
        serial_number="EMULATED",
        max_v_mps=1.2,
        max_omega_radps=math.radians(300.0),
        accel_mps2=0.3,
        rot_accel_radps2=math.radians(100.0),
    )
    connect(emu)
    emu.on_bytes(ar.command_int(ar.SETV, 750), 0.0)  # working limits follow SETV / SETRV
    emu.on_bytes(ar.command_int(ar.SETRV, 90), 0.0)
    sent(emu)
    emu.on_bytes(ar.command_int(ar.CONFIG, 1), 0.0)
    out = sent(emu)
    assert out[:2] == b"\xfa\xfb"
    payload = out[3 : 3 + out[2] - 2]
    assert ar.checksum(payload) == struct.unpack(">H", out[3 + out[2] - 2 : 3 + out[2]])[0]
    head = (
        b"\x20"
        + b"Pioneer\x00"
        + b"p3dx-sh\x00"
        + b"EMULATED\x00"
        + b"\x00"
        + bytes.fromhex("2c01 b004 6400 2c01 0000")  # RotVelTop 300, TransVelTop 1200,
        #                 RotAccTop 100, TransAccTop 300, PwmMax 0
        + b"ptinav\x00"
        + bytes.fromhex("64 04 00")
    )  # SIP 100 ms, HOSTBAUD 115200, AUX1
    assert payload.startswith(head)
    cfg = ar.parse_config_packet(payload)
    assert (cfg.watchdog_ms, cfg.rot_vel_max, cfg.trans_vel_max) == (2000, 90, 750)
    assert (cfg.rot_accel, cfg.rot_decel, cfg.trans_accel, cfg.trans_decel) == (100, 100, 300, 300)
    assert (cfg.ticks_mm, cfg.autobaud, cfg.firmware_version) == (128, 0, "ptinav")
    # the working limits sit after 12 more bytes of sonar, battery, watchdog and stall fields
    off = len(head) + 2 + 2 + 1 + 2 + 2 + 2 + 1 + 2 + 2 + 2 + 2
    assert payload[off : off + 4] == bytes.fromhex("5a00 ee02")  # RotVelMax 90, TransVelMax 750
    assert ar.build_config_packet(cfg) == payload
    # without an argument (P3OM) the same packet comes back
    emu.on_bytes(ar.command(ar.CONFIG), 0.0)
    assert sent(emu) == out


def test_configpac_codec_is_exact_and_rejects_what_does_not_fit():
    short = b"\x20Pioneer\x00p3dx\x00SN1\x00\x01" + bytes.fromhex("f401")
    cfg = ar.parse_config_packet(short)  # an older ARCOS sends fewer fields
    assert (cfg.robot_type, cfg.subtype, cfg.serial_number, cfg.four_mots, cfg.rot_vel_top) == (
        "Pioneer",
        "p3dx",
        "SN1",
        1,
        500,
    )
    assert cfg.trans_vel_top == 0
    with pytest.raises(ar.ProtocolError):
        ar.parse_config_packet(b"\x20Pioneer")  # string without its NUL
    with pytest.raises(ar.ProtocolError):
        ar.parse_config_packet(short[:-1])  # cut inside RotVelTop
    with pytest.raises(ValueError, match="rot_vel_top"):
        ar.build_config_packet(ar.ArcosConfig(rot_vel_top=70000))
    with pytest.raises(ValueError, match="NUL"):
        ar.build_config_packet(ar.ArcosConfig(name="a\x00b"))


def test_world_configpac_reports_the_simulated_robots_limits(tmp_path):
    from ptinav.emulated_robot import EmulatedRobot
    from ptinav.sim.scenario import load_scenario

    world = EmulatedRobot(load_scenario("fig7"), tmp_path / "ports", tcp_port=None)
    try:
        cfg = world.p3dx.arcos_config()
    finally:
        for emu in world.emulators:
            emu.link.close()
    rp = world.robot.params
    assert cfg.trans_vel_top == round(rp.max_speed_m_s * 1000)
    assert cfg.rot_vel_top == round(math.degrees(rp.max_turn_rate_rad_s))
    assert (cfg.trans_accel, cfg.rot_accel) == (
        round(rp.accel_m_s2 * 1000),
        round(math.degrees(rp.turn_accel_rad_s2)),
    )
    assert (cfg.robot_type, cfg.subtype) == ("Pioneer", "p3dx-sh")


# --- LMS 2xx ------------------------------------------------------------------------------
from ptinav.emulators.lms200 import LMS_MODELS, LMS200Emulator  # noqa: E402

N = 181


def lms_reply(command: int, data: bytes, status: int = 0x10) -> bytes:
    """An LMS→host telegram written out: STX, 0x80, length, command, data, status, CRC."""
    head = (
        bytes((0x02, 0x80)) + struct.pack("<H", len(data) + 2) + bytes((command,)) + data + bytes((status,))
    )
    return head + struct.pack("<H", lms.crc16(head))


def test_lms_reply_helper_reproduces_the_vendor_example():
    # TL Table 7-20: the mode reply 02 80 03 00 A0 00 10 16 0A
    assert lms_reply(0xA0, b"\x00") == bytes.fromhex("02 80 03 00 a0 00 10 16 0a")


@pytest.mark.parametrize(
    "model, type_string, reflectivity",
    [
        ("200-30106", b"LMS200;30106", False),
        ("291-S14", b"LMS291;S14", True),
        ("211-S14", b"LMS211;S14", True),
        ("291-S05", b"LMS291;S05", False),
    ],
)
def test_lms_models_answer_with_their_type_string_and_reflectivity_support(
    made, model, type_string, reflectivity
):
    emu = made(LMS200Emulator, model=model)
    emu.on_bytes(lms.type_request(), 0.0)
    assert sent(emu) == b"\x06" + lms_reply(0xBA, type_string)
    emu.on_bytes(lms.range_reflectivity_request(1, N), 0.0)
    assert sent(emu) == b"\x06" + lms_reply(0xA0, b"\x00" if reflectivity else b"\x02")
    assert emu.streaming == ("c4" if reflectivity else None)


def test_lms_model_names_are_checked():
    assert set(LMS_MODELS) >= {"200-30106", "291-S14"}
    with pytest.raises(ValueError, match="expected one of 200-30106"):
        LMS200Emulator(model="200-S14")
    with pytest.raises(ValueError, match="either model or type_string"):
        LMS200Emulator(model="291-S14", type_string="LMS291;S14")


def test_lms_reset_acknowledges_restarts_deaf_and_sends_power_on_at_9600_baud(made):
    emu = made(LMS200Emulator, model="291-S14", boot_time_s=2.0)
    emu.on_bytes(lms.baud_request(38400), 0.0)
    emu.on_bytes(lms.continuous_all_request(), 0.0)
    sent(emu)
    assert emu.baud == 38400 and emu.streaming == "b0"
    reset = lms.request(0x10)
    assert reset == bytes.fromhex("02 00 01 00 10 34 12")  # as a client sends it
    emu.on_bytes(reset, 10.0)
    assert [rate for _, rate in emu._out] == [38400]  # ACK and 0x91 leave at the old rate
    assert sent(emu) == b"\x06" + lms_reply(0x91, b"")
    assert emu.baud == 9600 and emu.streaming is None and emu.operating_mode == 0x25
    emu.on_bytes(lms.status_request(), 10.5)  # deaf while it restarts
    assert emu.on_tick(11.9) <= 12.0 and sent(emu) == b""
    emu.on_tick(12.0)
    assert [rate for _, rate in emu._out] == [9600]
    assert sent(emu) == lms_reply(0x90, b"LMS291;S14")  # power-on message, no ACK
    emu.on_bytes(lms.status_request(), 12.1)  # and it answers again, at 9600 baud
    out = sent(emu)
    assert out[:6] == b"\x06" + bytes.fromhex("02 80 9a 00 b1")
    assert lms.LmsStatus.from_bytes(out[6 : 6 + 152]).baudrate == 9600


def ramp_source(values):
    """A scan source that hands out the given scans in turn (metres)."""
    it = iter(values)
    return lambda: (np.asarray(next(it), dtype=float), np.zeros(N))


def run_scans(emu, n, t0=100.0):
    """n scan periods of continuous output; what was sent (the line keeps up)."""
    period = 1.0 / emu.scan_rate_hz
    out = b""
    for i in range(n):
        emu.on_tick(t0 + i * period)
        out += sent(emu)
    return out


def test_lms_mean_values_0x26_send_the_mean_of_every_n_scans_as_0xb6(made):
    a, b = np.full(N, 1.0), np.full(N, 1.2)
    a[5], b[6], a[7], b[7] = np.nan, np.nan, np.nan, np.nan  # one, the other, both lost
    emu = made(LMS200Emulator, ramp_source([a, b, a, b]), units_mm=True)
    emu.on_bytes(lms.mean_values_request(2), 0.0)
    assert lms.mean_values_request(2) == lms.request(0x20, b"\x26\x02")
    assert sent(emu) == b"\x06" + lms_reply(0xA0, b"\x00")
    out = run_scans(emu, 2)
    values = [1100] * N
    values[5], values[6], values[7] = 1200, 1000, 0x1FFF
    body = b"\x02" + struct.pack("<H", N | 0x4000) + struct.pack(f"<{N}H", *values)
    assert out == lms_reply(0xB6, body)
    n, raw = lms.decode_b6(body)
    assert n == 2 and raw.codes[0] == 1100 and raw.units_mm
    assert run_scans(emu, 1, t0=200.0) == b""  # half of the next mean


def test_lms_subrange_0x27_and_mean_subrange_0x28(made):
    ranges = np.linspace(1.0, 1.18, N)
    emu = made(LMS200Emulator, lambda: (ranges, np.zeros(N)), units_mm=True)
    emu.on_bytes(lms.subrange_request(10, 12), 0.0)
    assert lms.subrange_request(10, 12) == lms.request(0x20, bytes.fromhex("27 0a00 0c00"))
    assert sent(emu) == b"\x06" + lms_reply(0xA0, b"\x00")
    out = run_scans(emu, 1)
    body = bytes.fromhex("0a00 0c00") + struct.pack("<HHHH", 3 | 0x4000, 1009, 1010, 1011)
    assert out == lms_reply(0xB7, body)
    assert lms.decode_b7(body)[2].codes.tolist() == [1009, 1010, 1011]
    emu.on_bytes(lms.mean_subrange_request(3, 181, 181), 0.0)
    assert sent(emu) == b"\x06" + lms_reply(0xA0, b"\x00")
    out = run_scans(emu, 3, t0=200.0)
    body = bytes.fromhex("03 b500 b500") + struct.pack("<HH", 1 | 0x4000, 1180)
    assert out == lms_reply(0xBF, body)
    # arguments outside the device's range are not possible (result 2)
    for bad in (
        lms.request(0x20, b"\x26\x01"),
        lms.request(0x20, bytes.fromhex("27 0000 0500")),
        lms.request(0x20, bytes.fromhex("27 0500 b600")),
        lms.request(0x20, b"\x27\x01"),
    ):
        emu.on_bytes(bad, 0.0)
        assert sent(emu) == b"\x06" + lms_reply(0xA0, b"\x02")


def test_lms_real_time_indices_end_every_measured_value_telegram(made):
    ranges = np.full(N, 2.0)
    emu = made(LMS200Emulator, lambda: (ranges, np.zeros(N)), units_mm=True, availability=0x02)
    emu.on_bytes(lms.config_read_request(), 0.0)
    assert sent(emu)[6 + 4] == 0x02  # availability, block C of the configuration
    emu.on_bytes(lms.continuous_all_request(), 0.0)
    sent(emu)
    out = run_scans(emu, 2)
    values = struct.pack("<H", N | 0x4000) + struct.pack("<H", 2000) * N
    assert out == lms_reply(0xB0, values + b"\x01\x00") + lms_reply(0xB0, values + b"\x02\x01")
    plain = made(LMS200Emulator, lambda: (ranges, np.zeros(N)), units_mm=True)
    plain.on_bytes(lms.continuous_all_request(), 0.0)
    sent(plain)
    assert run_scans(plain, 1) == lms_reply(0xB0, values)  # without: no index bytes


# --- ptinav emulate --lms-variant ----------------------------------------------------------
def emulate_cli(tmp_path, *args):
    from typer.testing import CliRunner

    from ptinav.cli import app

    return CliRunner().invoke(
        app,
        [
            "emulate",
            "fig7",
            "--duration",
            "0",
            "--tcp-port",
            "-1",
            "--port-dir",
            str(tmp_path / "ports"),
            *args,
        ],
    )


@pytest.mark.parametrize("variant, type_string", [(None, "LMS291;S14"), ("200-30106", "LMS200;30106")])
def test_ptinav_emulate_presents_the_chosen_lms_variant(tmp_path, variant, type_string):
    res = emulate_cli(tmp_path, *(() if variant is None else ("--lms-variant", variant)))
    assert res.exit_code == 0, res.output
    assert f"({type_string}, boots at 9600 baud)" in res.output


def test_ptinav_emulate_names_the_variants_for_an_unknown_one(tmp_path, capsys):
    from ptinav.cli import main

    code = main(
        [
            "emulate",
            "fig7",
            "--duration",
            "0",
            "--tcp-port",
            "-1",
            "--port-dir",
            str(tmp_path / "ports"),
            "--lms-variant",
            "200-S14",
        ]
    )
    err = capsys.readouterr().err
    assert code == 2
    assert err.strip().splitlines() == [
        "ptinav: error: LMS variant '200-S14': expected one of 200-30106, 211-30106, "
        "221-30106, 291-S05, 211-S14, 221-S14, 291-S14"
    ]


def test_world_lms_variant_sets_type_string_reflectivity_and_indices(tmp_path):
    from ptinav.emulated_robot import EmulatedRobot
    from ptinav.sim.scenario import load_scenario

    for variant, refl, rt in (("200-30106", False, True), ("291-S14", True, False)):
        world = EmulatedRobot(
            load_scenario("fig7"),
            tmp_path / variant,
            tcp_port=None,
            lms_variant=variant,
            lms_real_time_indices=rt,
        )
        try:
            assert world.lms.type_string == LMS_MODELS[variant].type_string
            assert world.lms.supports_reflectivity is refl
            assert world.lms.config.availability == (0x02 if rt else 0)
        finally:
            for emu in world.emulators:
                emu.link.close()


# --- the rows of the scope table that refuse or ignore -----------------------------------
@pytest.mark.parametrize(
    "request_payload",
    [
        b"\x20\x10",
        b"\x20\x20",
        b"\x20\x23",
        b"\x20\x29\x01\x00\xb5\x00",
        b"\x20\x2a",
        b"\x20\x2b",
        b"\x20\x2c",
        b"\x20\x2e",
        b"\x20\x99",
    ],
)
def test_lms_modes_the_emulator_lacks_are_answered_not_possible(made, request_payload):
    emu = made(LMS200Emulator)
    emu.on_bytes(lms.request(request_payload[0], request_payload[1:]), 0.0)
    assert sent(emu) == b"\x06" + lms_reply(0xA0, b"\x02")
    assert emu.streaming is None


@pytest.mark.parametrize("command", [0x33, 0x35, 0x40, 0x66, 0x75])
def test_lms_commands_the_emulator_lacks_are_answered_incorrect_command(made, command):
    emu = made(LMS200Emulator)
    emu.on_bytes(lms.request(command), 0.0)
    head = bytes((0x02, 0x80, 0x03, 0x00, 0x92, command, 0x10))
    assert sent(emu) == b"\x06" + head + struct.pack("<H", lms.crc16(head))


def test_lms_range_reflectivity_carries_both_indices_with_real_time_indices(made):
    ranges = np.full(N, 2.0)
    emu = made(
        LMS200Emulator, lambda: (ranges, np.full(N, 7)), model="291-S14", units_mm=True, availability=0x02
    )
    emu.on_bytes(lms.range_reflectivity_request(1, 2), 0.0)
    sent(emu)
    out = run_scans(emu, 1)
    body = (
        struct.pack("<H", N)
        + struct.pack("<H", 2000) * N
        + struct.pack("<HHH", 2, 1, 2)
        + b"\x07\x07"
        + b"\x01\x00"
    )
    assert out == lms_reply(0xC4, body)


@pytest.mark.parametrize(
    "packet",
    [
        ar.command_int(8, 500),
        ar.command_int(9, 30),
        ar.command_int(12, 90),
        ar.command_int(13, 45),
        ar.command_int(ar.HOSTBAUD, 2),
        ar.command_int(ar.SETA, 100),
        ar.command_int(ar.SONAR, 1),
        ar.command_int(40, 1),
        ar.command_int(200, 1),
    ],
)
def test_arcos_commands_the_emulator_lacks_are_ignored(made, packet):
    emu = made(P3DXEmulator)
    connect(emu)
    emu.on_bytes(packet, 0.5)
    assert sent(emu) == b""
    assert (emu.v_cmd, emu.omega_cmd, emu.connected) == (0.0, 0.0, True)
    assert emu._last_packet == 0.5  # it still feeds the watchdog


def test_configpac_of_out_of_range_settings_is_clamped_not_a_dead_emulator(made):
    emu = made(P3DXEmulator, max_v_mps=100.0, watchdog_s=120.0, sip_period_s=0.5)
    connect(emu)
    emu.on_bytes(ar.command(ar.CONFIG), 0.0)
    out = sent(emu)
    cfg = ar.parse_config_packet(out[3 : 3 + out[2] - 2])
    assert (cfg.trans_vel_top, cfg.watchdog_ms, cfg.sip_cycle_ms) == (0xFFFF, 0xFFFF, 255)


def test_p3dx_emulator_strings_that_cannot_go_on_the_wire_are_refused_up_front():
    with pytest.raises(ValueError, match="serial_number: must be ASCII"):
        P3DXEmulator(serial_number="Nr. 1\x00")
    with pytest.raises(ValueError, match="name: must be ASCII"):
        P3DXEmulator(name="Straßenroboter")
