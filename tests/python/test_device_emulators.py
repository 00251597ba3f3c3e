"""Drivers against emulators over pseudo-terminals (and TCP for the P3-DX): start-up
sequences, streaming, faults and the typed errors (docs/devices.md)."""

import math
import time

import numpy as np
import pytest
import serial

from ptinav.devices import errors
from ptinav.devices.gyro import CrossbowVG700
from ptinav.devices.lms200 import LMS200
from ptinav.devices.p3dx import P3DX, VelocityLimits
from ptinav.emulators.gyro import VG700Emulator
from ptinav.emulators.lms200 import LMS200Emulator
from ptinav.emulators.p3dx import P3DXEmulator, P3DXState
from ptinav.emulators.pty import DeviceEmulator, FaultConfig, PtyLink
from ptinav.protocols import lms200 as lms

N = 181
RANGES = np.linspace(0.5, 7.5, N)
RANGES[[3, 40]] = [np.nan, 9.0]  # no echo; beyond the 8 m millimetre scale
REFL = (np.arange(N) * 7) % 256


def scan_source():
    return RANGES, REFL


def wait_until(cond, timeout_s=2.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if cond():
            return True
        time.sleep(0.01)
    return cond()


@pytest.fixture
def emulators():
    started = []

    def make(cls, *args, **kwargs):
        emu = cls(*args, **kwargs).start()
        started.append(emu)
        return emu

    yield make
    for emu in started:
        emu.stop()
        assert emu.error is None, emu.error


def assert_scan_matches_source(scan):
    expect = np.rint(RANGES * 1000.0) / 1000.0
    valid = np.isfinite(RANGES) & (RANGES < 8.183)
    assert np.array_equal(scan.valid, valid)
    assert np.allclose(scan.ranges_m[valid], expect[valid])
    assert np.all(np.isnan(scan.ranges_m[~valid]))


# --- SICK LMS 2xx -----------------------------------------------------------------------
def test_lms_start_up_switches_to_500_kbaud_and_mm_and_streams_range_and_reflectivity(emulators):
    emu = emulators(LMS200Emulator, scan_source, type_string="LMS291;S14")
    assert emu.baud == 9600 and emu.config.units == 0  # boots at 9600 baud, cm
    d = LMS200(emu.port)
    t0 = time.monotonic()
    d.open()
    try:
        assert d.type_string == "LMS291;S14" and d.reflectivity_enabled
        assert emu.baud == 500000 and emu.link.line_baud() == 500000  # both sides switched
        assert d.status.baudrate == 500000 and d.config.units == 1 and emu.config.units == 1
        assert (emu.angle_deg, emu.resolution_cdeg, emu.streaming) == (180, 100, "c4")
        scans = [d.read_scan(0.5) for _ in range(20)]
        t1 = time.monotonic()
        for s in scans:
            assert_scan_matches_source(s)
            assert np.array_equal(s.reflectivity, REFL)
            assert s.bearings_rad[0] == pytest.approx(-math.pi / 2)
        times = np.array([s.t_monotonic for s in scans])
        assert np.all(np.diff(times) > 0) and t0 < times[0] and times[-1] <= t1
        # 75 Hz within the timing jitter of a loaded machine
        assert 40.0 < d.scan_rate_hz < 110.0
        c = d.counters
        assert c.link.crc_errors == 0 and c.scans >= 20 and c.scans_rejected == 0
    finally:
        d.close()
    assert wait_until(lambda: emu.baud == 9600 and emu.streaming is None)


def test_lms_without_reflectivity_falls_back_to_all_values_output(emulators):
    emu = emulators(LMS200Emulator, scan_source)  # "LMS200;30106"
    with LMS200(emu.port, baud_switch_settle_s=0.02) as d:
        assert not d.reflectivity_enabled and emu.streaming == "b0"
        s = d.read_scan(0.5)
        assert s.reflectivity is None
        assert_scan_matches_source(s)


def test_lms_with_the_wrong_type_string_is_a_wrong_device(emulators):
    emu = emulators(LMS200Emulator, scan_source, type_string="PLS101-312")
    with pytest.raises(errors.WrongDevice, match="PLS101-312"):
        LMS200(emu.port).open()


def test_lms_missing_port_is_port_not_found_naming_the_path(tmp_path):
    path = str(tmp_path / "no-such-tty")
    with pytest.raises(errors.PortNotFound, match="no-such-tty"):
        LMS200(path).open()


def test_lms_silent_port_is_a_device_timeout():
    link = PtyLink()
    try:
        with pytest.raises(errors.DeviceTimeout, match="9600, 500000"):
            LMS200(link.path, ack_timeout_s=0.05).open()
    finally:
        link.close()


def test_lms_emulator_ignores_a_host_at_the_wrong_rate_and_naks_a_bad_crc(emulators):
    emu = emulators(LMS200Emulator, scan_source)
    with serial.Serial(emu.port, 38400, timeout=0.3) as s:  # the LMS is at 9600
        s.write(lms.status_request())
        assert s.read(1) == b""
    assert emu.stats.baud_mismatch_bytes >= 7 and emu.requests == 0
    with serial.Serial(emu.port, 9600, timeout=0.5) as s:
        bad = bytearray(lms.status_request())
        bad[-1] ^= 0xFF
        s.write(bytes(bad))
        assert s.read(1) == bytes((lms.NAK,))
        s.write(lms.status_request())
        assert s.read(1) == bytes((lms.ACK,))
        reply = s.read(4 + 154 + 2)
        assert reply[:4] == bytes.fromhex("02 80 9A 00") and reply[4] == lms.REPLY_STATUS
        # a scan on request (QM C.8) and the error list (empty) for other LMS clients
        s.write(bytes.fromhex("02 00 02 00 30 01 31 18"))
        assert s.read(1) == bytes((lms.ACK,))
        t = lms.TelegramParser().feed(s.read(4 + 1 + 2 + 362 + 1 + 2))
        raw = lms.decode_b0(t[0].data)
        assert t[0].command == lms.REPLY_VALUES and raw.units_mm is False  # boots in cm
        assert raw.codes[0] == round(RANGES[0] * 100)
        s.write(lms.request(lms.CMD_ERRORS))
        assert s.read(1 + 8) == bytes((lms.ACK,)) + lms.reply(lms.CMD_ERRORS)


def test_lms_bit_flips_are_rejected_by_crc_and_streaming_goes_on(emulators):
    emu = emulators(LMS200Emulator, scan_source, type_string="LMS291;S14")
    with LMS200(emu.port, baud_switch_settle_s=0.02) as d:
        # ~1 flipped bit per 6 scans and 1 lost byte per 12
        emu.faults = FaultConfig(bit_flip_rate=3e-4, drop_rate=1.5e-4, seed=7)
        got = []
        deadline = time.monotonic() + 0.7
        while time.monotonic() < deadline:
            try:
                got.append(d.read_scan(0.2))
            except errors.DeviceTimeout:
                pass
        assert emu.stats.bits_flipped > 0 and emu.stats.bytes_dropped > 0
        c = d.counters
        assert c.link.crc_errors + c.link.framing_errors >= 1
        assert c.link.naks == c.naks == 0  # a flipped byte in a scan is not an answer
        assert len(got) > 20
        for s in got:  # nothing corrupted gets through
            assert_scan_matches_source(s)
            assert np.array_equal(s.reflectivity, REFL)


def test_lms_stall_times_out_reads_and_streaming_resumes(emulators):
    emu = emulators(LMS200Emulator, scan_source)
    with LMS200(emu.port, baud_switch_settle_s=0.02) as d:
        d.read_scan(0.5)
        emu.stall(0.4)
        while True:  # scans already on the way before the stall
            try:
                d.read_scan(0.03)
            except errors.DeviceTimeout:
                break
        with pytest.raises(errors.DeviceTimeout, match="no scan"):
            d.read_scan(0.15)
        assert_scan_matches_source(d.read_scan(1.0))


def test_lms_port_close_and_reopen_is_connection_lost_then_a_new_start_up_works(emulators, tmp_path):
    emu = emulators(LMS200Emulator, scan_source, symlink=tmp_path / "lms")
    d = LMS200(str(tmp_path / "lms"), baud_switch_settle_s=0.02)
    d.open()
    try:
        d.read_scan(0.5)
        emu.reopen_port(0.2)
        with pytest.raises(errors.ConnectionLost):
            deadline = time.monotonic() + 2.0
            while time.monotonic() < deadline:
                d.read_scan(0.1)
        d.close()
        assert wait_until(lambda: emu.link.generation == 1)
        d.open()  # the scanner kept 500 kbaud and streaming: found by probing
        assert emu.baud == 500000
        assert_scan_matches_source(d.read_scan(0.5))
        assert emu.stats.reopens == 1
    finally:
        d.close()


# --- Pioneer P3-DX ------------------------------------------------------------------------
LIMITS = VelocityLimits(max_v_mps=0.5, max_omega_radps=1.0)


def test_p3dx_handshake_opens_enables_and_streams_sips_and_encoders(emulators):
    emu = emulators(P3DXEmulator, name="robby")
    with P3DX(emu.port, LIMITS) as d:
        assert (d.robot_name, d.robot_type, d.robot_subtype) == ("robby", "Pioneer", "p3dx-sh")
        assert emu.connected and emu.opened and emu.motors_enabled and emu.encoder_stream
        assert emu.v_max_mps == pytest.approx(0.5) and emu.omega_max_radps == pytest.approx(math.radians(57))
        sip = d.read_sip(0.5)
        assert sip.motors_enabled and not sip.moving
        enc = d.read_encoders(0.5)
        assert enc.d_left_ticks == 0
    assert wait_until(lambda: not emu.connected)  # CLOSE on context exit
    assert emu.sessions == 1


def test_p3dx_velocity_command_moves_the_emulated_robot_and_is_clamped(emulators):
    calls = []
    state = P3DXState()

    def on_command(v, w):
        calls.append((v, w))
        state.v_left_mps = state.v_right_mps = v

    emu = emulators(P3DXEmulator, on_command, lambda: state)
    with P3DX(emu.port, LIMITS, pulse_period_s=0.2) as d:
        assert d.set_velocity(0.3, 0.0) == (pytest.approx(0.3), 0.0)
        assert wait_until(lambda: calls and calls[-1] == (pytest.approx(0.3), 0.0))
        sent = d.set_velocity(5.0, -9.0)  # beyond the limits
        assert sent[0] == pytest.approx(0.5) and -1.0 <= sent[1] < -0.98
        assert wait_until(lambda: calls[-1][0] == pytest.approx(0.5))
        assert calls[-1][1] == pytest.approx(math.radians(-57))
        assert wait_until(lambda: d.read_sip(0.3).v_left_mps == pytest.approx(0.5))
        d.stop()
        assert wait_until(lambda: calls[-1] == (0.0, 0.0))
        with pytest.raises(ValueError, match="finite"):
            d.set_velocity(float("nan"), 0.0)


def test_p3dx_emergency_stop_zeroes_the_command_and_says_so_and_driving_resumes(emulators):
    calls, estops = [], []
    emu = emulators(
        P3DXEmulator,
        lambda v, w: calls.append((v, w)),
        P3DXState,
        on_estop=lambda: estops.append(list(calls)),
    )
    with P3DX(emu.port, LIMITS, pulse_period_s=0.2) as d:
        d.set_velocity(0.3, 0.2)
        assert wait_until(lambda: calls and calls[-1][0] == pytest.approx(0.3))
        d.stop()  # a plain STOP is not an emergency
        assert wait_until(lambda: calls[-1] == (0.0, 0.0))
        time.sleep(0.05)
        assert estops == [] and emu.estops == 0
        d.set_velocity(0.3, 0.0)
        assert wait_until(lambda: calls[-1][0] == pytest.approx(0.3))
        d.emergency_stop()
        assert d.last_command == (0.0, 0.0)
        assert wait_until(lambda: emu.estops == 1)
        assert estops[0][-1] == (0.0, 0.0)  # the zero command came first
        d.set_velocity(0.2, 0.0)  # the motors stayed enabled
        assert wait_until(lambda: calls[-1][0] == pytest.approx(0.2))


def test_p3dx_odometry_and_encoders_follow_the_built_in_model(emulators):
    emu = emulators(P3DXEmulator)
    with P3DX(emu.port, LIMITS) as d:
        d.set_velocity(0.4, 0.0)
        readings = []
        deadline = time.monotonic() + 0.6
        while time.monotonic() < deadline:
            d.poll(0.05)
            try:
                while True:
                    readings.append(d.read_encoders(0.0))
            except errors.DeviceTimeout:
                pass
        d.stop()
        d.poll(0.3)  # let the SIPs catch up with the stopped model
        k = d.params.ticks_per_m
        travelled = sum(r.d_left_m for r in readings)
        assert travelled == pytest.approx((readings[-1].left_ticks - readings[0].left_ticks) / k)
        assert 0.1 < travelled < 0.3
        assert d.odometry.x_m == pytest.approx(emu.model.state.x_m, abs=0.02)
        assert abs(d.odometry.y_m) < 1e-3


def test_p3dx_watchdog_stops_a_silent_client_and_pulse_keeps_it_alive(emulators):
    emu = emulators(P3DXEmulator, watchdog_s=0.3)
    with P3DX(emu.port, LIMITS, pulse_period_s=None) as d:
        d.set_velocity(0.2, 0.0)
        time.sleep(0.6)
        assert emu.watchdog_trips == 1 and emu.v_cmd == 0.0 and emu.watchdog_stopped
        d.set_velocity(0.2, 0.0)  # the next command moves it again
        assert wait_until(lambda: emu.v_cmd == pytest.approx(0.2))
    emu2 = emulators(P3DXEmulator, watchdog_s=0.3)
    with P3DX(emu2.port, LIMITS, pulse_period_s=0.1) as d:
        d.set_velocity(0.2, 0.0)
        time.sleep(0.7)
        assert emu2.watchdog_trips == 0 and emu2.v_cmd == pytest.approx(0.2)


def test_p3dx_reads_the_servers_watchdog_and_pulses_within_half_of_it(emulators):
    # ARCOS's watchdog is a FLASH parameter no client command sets; CONFIGpac reports it.
    # A server whose watchdog (0.3 s) is shorter than the configured keep-alive (0.5 s)
    # would stop a client that is alive but holds the robot still; the driver pulses at
    # half the reported watchdog instead.
    emu = emulators(P3DXEmulator, watchdog_s=0.3)
    with P3DX(emu.port, LIMITS, pulse_period_s=0.5) as d:
        assert emu.config_packets_sent == 1
        assert d.watchdog_s == pytest.approx(0.3)
        assert d.effective_pulse_period_s == pytest.approx(0.15)
        info = d.server_info()
        assert info["watchdog_s"] == pytest.approx(0.3) and info["serial_number"] == "EMULATED"
        assert info["pulse_period_s"] == pytest.approx(0.15) and info["subtype"] == "p3dx-sh"
        d.set_velocity(0.2, 0.0)
        n = emu.packets_received
        assert wait_until(lambda: emu.packets_received >= n + 6, 5.0)  # PULSEs kept coming
        assert emu.watchdog_trips == 0 and emu.v_cmd == pytest.approx(0.2)
    # a CONFIGpac claiming a watchdog of 4 ms does not make PULSE a flood
    emu2 = emulators(P3DXEmulator, watchdog_s=0.004)
    with P3DX(emu2.port, LIMITS, pulse_period_s=0.5) as d:
        assert d.watchdog_s == pytest.approx(0.004)
        assert d.effective_pulse_period_s == pytest.approx(0.05)


def test_p3dx_without_a_configpac_keeps_its_own_pulse_period(emulators):
    class NoConfig(P3DXEmulator):  # an older server: CONFIG is ignored
        def _handle(self, p, now):
            if self.connected and p[0] == 18:
                return
            super()._handle(p, now)

    emu = emulators(NoConfig)
    with P3DX(emu.port, LIMITS, pulse_period_s=0.5, config_timeout_s=0.2) as d:
        assert d.server_config is None and d.watchdog_s is None
        assert d.effective_pulse_period_s == 0.5 and d.server_info()["watchdog_s"] is None
        assert emu.opened and d.read_sip(0.5) is not None


def test_p3dx_over_tcp(emulators):
    emu = emulators(P3DXEmulator, tcp_address=("127.0.0.1", 0))
    assert emu.port.startswith("socket://127.0.0.1:")
    with P3DX(emu.port, LIMITS) as d:
        d.set_velocity(0.1, 0.5)
        assert wait_until(lambda: emu.v_cmd == pytest.approx(0.1))
        assert emu.omega_cmd == pytest.approx(math.radians(29))
        assert d.read_sip(0.5).battery_v == pytest.approx(12.5)


def test_p3dx_of_another_subtype_is_a_wrong_device(emulators):
    emu = emulators(P3DXEmulator, subtype="p3at-sh")
    with pytest.raises(errors.WrongDevice, match="p3at-sh"):
        P3DX(emu.port, LIMITS).open()


def test_p3dx_silent_port_is_a_device_timeout_and_missing_address_port_not_found():
    link = PtyLink()
    try:
        with pytest.raises(errors.DeviceTimeout, match="handshake"):
            P3DX(link.path, LIMITS, sync_timeout_s=0.05, sync_attempts=2).open()
    finally:
        link.close()
    with pytest.raises(errors.PortNotFound, match="socket://127.0.0.1:1"):
        P3DX("socket://127.0.0.1:1", LIMITS).open()


def test_p3dx_emulator_restarts_the_handshake_on_an_out_of_sequence_sync(emulators):
    from ptinav.protocols import arcos as ar

    emu = emulators(P3DXEmulator)
    with serial.Serial(emu.port, 115200, timeout=0.3) as s:
        s.write(ar.command(ar.SYNC1))
        assert s.read(6) == b""
        s.write(ar.command(ar.SYNC0))
        assert s.read(6) == ar.command(ar.SYNC0)


# --- gyro -------------------------------------------------------------------------------
def test_gyro_streams_rep103_body_rates_from_the_callback(emulators):
    t0 = time.monotonic()

    def rates():
        return (0.1, -0.2, 0.3 * math.sin(time.monotonic() - t0))

    emu = emulators(VG700Emulator, rates)
    with CrossbowVG700(emu.port) as g:
        assert emu.mode == "scaled" and emu.continuous
        samples = [g.read(0.2) for _ in range(30)]
    lsb = math.radians(200.0 * 1.5 / 32767)
    for s in samples:
        assert s.rates_radps[:2] == pytest.approx([0.1, -0.2], abs=lsb)
        assert abs(s.rates_radps[2]) <= 0.3 + lsb
    times = np.array([s.t_monotonic for s in samples])
    assert np.all(np.diff(times) > 0)
    assert 40 < (len(times) - 1) / (times[-1] - times[0]) < 200  # about 100 Hz
    assert wait_until(lambda: not emu.continuous)  # 'P' on close


class _Stranger(DeviceEmulator):
    """Answers every byte with '?' at 38400 baud."""

    def on_bytes(self, data, now):
        self.send(b"?" * len(data))


def test_gyro_answered_wrongly_is_a_wrong_device_and_silence_a_timeout(emulators):
    emu = emulators(_Stranger, PtyLink(baud=38400), baud=38400)
    with pytest.raises(errors.WrongDevice, match="ping"):
        CrossbowVG700(emu.port, timeout_s=0.1).open()
    link = PtyLink()
    try:
        with pytest.raises(errors.DeviceTimeout, match="ping"):
            CrossbowVG700(link.path, timeout_s=0.05).open()
    finally:
        link.close()


def test_gyro_bit_flips_cost_packets_but_never_corrupt_them(emulators):
    # An 8-bit sum sees every single flipped bit in a packet; rates low enough that two
    # flips in one packet (which it can miss) practically never happen.
    emu = emulators(VG700Emulator, lambda: (0.05, 0.0, -0.05))
    with CrossbowVG700(emu.port) as g:
        emu.faults = FaultConfig(bit_flip_rate=0.003, seed=3)
        got = []
        deadline = time.monotonic() + 0.6
        while time.monotonic() < deadline:
            try:
                got.append(g.read(0.1))
            except errors.DeviceTimeout:
                pass
        c = g.counters
    assert emu.stats.bits_flipped > 0
    assert c.checksum_errors + c.unconfirmed + c.dropped_partial > 0
    assert len(got) > 20
    lsb = math.radians(200.0 * 1.5 / 32767)
    for s in got:
        assert s.rates_radps == pytest.approx([0.05, 0.0, -0.05], abs=lsb)


def test_fault_configuration_is_validated():
    with pytest.raises(ValueError, match="bit_flip_rate"):
        FaultConfig(bit_flip_rate=1.5)
    with pytest.raises(ValueError, match="stall_period_s"):
        FaultConfig(stall_period_s=0.0)


def test_scheduled_stalls_silence_the_gyro_periodically(emulators):
    emu = emulators(VG700Emulator, lambda: (0.0, 0.0, 0.1))
    with CrossbowVG700(emu.port) as g:
        emu.faults = FaultConfig(stall_period_s=0.3, stall_duration_s=0.15)
        times = []
        deadline = time.monotonic() + 1.0
        while time.monotonic() < deadline:
            try:
                times.append(g.read(0.05).t_monotonic)
            except errors.DeviceTimeout:
                pass
    gaps = np.diff(times)
    assert emu.stats.stalls >= 2
    assert np.sum(gaps > 0.12) >= 2  # the silent periods
    assert len(times) > 30  # and the stream in between
