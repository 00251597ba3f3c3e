"""The real-time loop against fake devices: watchdogs, resumption, bounded commands,
odometry hand-over, and the Ctrl-C / SIGTERM path. No hardware, no emulators.

The timing tests drive :meth:`NavigationLoop.step` with a fake clock, so "within one
check" is exact and no wall-clock time is asserted; the threaded tests use fake devices
with their own threads and assert orderings.
"""

import math
import os
import signal
import threading
import time
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from ptinav.core import NavigationParams, Pose, ScanLayout
from ptinav.devices.errors import ConnectionLost, DeviceTimeout
from ptinav.nav import (
    CommandLimiter,
    DeviceReader,
    EncoderSample,
    LoopParams,
    NavigationLoop,
    RateSample,
    RobotLimits,
    ScanSample,
    StatusLine,
    TaskParams,
    WatchdogParams,
    rate_sample,
)

BEAMS = 181
SCAN_DT = 1.0 / 75.0
GYRO_DT = 0.01
ENC_DT = 0.1
STEP = 0.005  # the fake main thread checks every 5 ms


class FakeClock:
    def __init__(self, t=100.0):
        self.now = t

    def __call__(self):
        return self.now


class FakeCycle:
    """Stands in for NavigationCycle: records what it is given, returns set commands."""

    def __init__(self, command=lambda i: (0.3, 0.2), reached_at=None, fail_at=None, gave_up_at=None):
        self.command = command
        self.reached_at = reached_at
        self.gave_up_at = gave_up_at
        self.fail_at = fail_at
        self.calls = []

    def reset(self, pose, t, goal):
        self.reset_args = (pose, t, goal)

    def run(self, times, ranges, refl, valid, gyro_t=None, gyro_rates=None, encoder_t=None, encoder_lr=None):
        i = len(self.calls)
        self.calls.append(
            {
                "times": np.array(times),
                "gyro_t": gyro_t,
                "encoder_t": encoder_t,
                "encoder_lr": encoder_lr,
                "shape": np.shape(ranges),
                "gyro_rates": gyro_rates,
            }
        )
        if self.fail_at is not None and i == self.fail_at:
            raise ValueError("gyro_t: not increasing")
        v, w = self.command(i)
        reached = self.reached_at is not None and i >= self.reached_at
        gave_up = self.gave_up_at is not None and i >= self.gave_up_at
        if gave_up:
            v, w = 0.0, 0.0
        return (
            SimpleNamespace(
                v_mps=v,
                omega_radps=w,
                heading_rad=0.0,
                distance_to_goal_m=1.0,
                blocked=False,
                reached=reached,
                gave_up=gave_up,
            ),
            SimpleNamespace(pose=Pose(x=0.01 * i)),
        )


class RecordingBase:
    """The base's command side: every set_velocity with the clock's time."""

    def __init__(self, clock):
        self.clock = clock
        self.commands = []
        self.log = []
        self.closed = False

    def set_velocity(self, v, w):
        self.commands.append((self.clock(), v, w))
        self.log.append(("velocity", v, w))
        return v, w

    def close(self):
        self.log.append(("close",))
        self.closed = True


class EstopBase(RecordingBase):
    """A base with an emergency stop (the P3-DX's E_STOP), logged as ("estop",)."""

    def __init__(self, clock):
        super().__init__(clock)
        self.estops = []

    def emergency_stop(self):
        self.estops.append(self.clock())
        self.log.append(("estop",))


def scan_at(t, valid=True):
    return ScanSample(t, np.full(BEAMS, 2.0), np.full(BEAMS, 90.0), np.full(BEAMS, valid))


class Streams:
    """Pushes scans (75 Hz), gyro (100 Hz) and encoders (10 Hz) into a loop as the fake
    clock passes their times, and steps the loop every 5 ms."""

    def __init__(self, loop, clock):
        self.loop, self.clock = loop, clock
        t0 = clock()
        self.next = {"scan": t0 + SCAN_DT, "gyro": t0 + GYRO_DT, "encoder": t0 + ENC_DT}
        self.on = {"scan": True, "gyro": True, "encoder": True}
        self.last = {"scan": None, "gyro": None, "encoder": None}
        self.usable = True
        self.results = []

    def run_until(self, t_end):
        while self.clock.now < t_end - 1e-12:
            self.clock.now += STEP
            now = self.clock.now
            for s, period in (("scan", SCAN_DT), ("gyro", GYRO_DT), ("encoder", ENC_DT)):
                while self.next[s] <= now:
                    t = self.next[s]
                    self.next[s] += period
                    if not self.on[s]:
                        continue
                    self.last[s] = t
                    if s == "scan":
                        self.loop.push_scan(scan_at(t, self.usable))
                    elif s == "gyro":
                        self.loop.push_gyro(RateSample(t, (0.0, 0.0, 0.01)))
                    else:
                        self.loop.push_encoder(EncoderSample(t, 0.03, 0.03))
            r = self.loop.step(now)
            if r is not None:
                self.results.append((now, r))
                return r
        return None


def make_loop(cycle=None, limits=RobotLimits(), watchdog=WatchdogParams(), base_cls=RecordingBase):
    clock = FakeClock()
    base = base_cls(clock)
    loop = NavigationLoop(
        object(),
        object(),
        base,
        (3.0, 0.0),
        cycle=cycle or FakeCycle(),
        limits=limits,
        watchdog=watchdog,
        status=StatusLine(0),
        clock=clock,
    )
    loop.start(clock())
    return loop, base, clock, Streams(loop, clock)


def test_the_nominal_cycle_period_is_k_scan_periods_of_the_scan_layout():
    def nominal(params=None):
        clock = FakeClock()
        loop = NavigationLoop(
            object(),
            object(),
            RecordingBase(clock),
            (3.0, 0.0),
            params=params,
            cycle=FakeCycle(),
            status=StatusLine(0),
            clock=clock,
        )
        assert loop.limiter.max_dt_s == loop.metrics.nominal_period_s == loop.nominal_period_s
        return loop.nominal_period_s

    assert nominal() == 7 / 75.0  # bit for bit what 7 scans at 75 Hz always gave
    assert nominal(NavigationParams(scans_per_cycle=5, scan=ScanLayout(scan_period_s=0.02))) == pytest.approx(
        0.1
    )


def commands_between(base, t0, t1):
    return [(t, v, w) for t, v, w in base.commands if t0 < t <= t1]


@pytest.mark.parametrize("stream, timeout", [("scan", 0.2), ("gyro", 0.2), ("encoder", 0.5)])
def test_a_silent_stream_stops_the_robot_at_its_first_check_and_the_loop_resumes(stream, timeout):
    loop, base, clock, streams = make_loop()
    streams.run_until(clock.now + 1.0)
    assert any(v > 0 for _, v, _ in base.commands), "the robot was driving"
    streams.on[stream] = False
    silent_from = clock.now
    streams.run_until(clock.now + timeout + 0.3)
    last = streams.last[stream]
    stops = [(t, v, w) for t, v, w in base.commands if t > last and v == 0.0 and w == 0.0]
    assert stops, "v = w = 0 was sent"
    t_stop = stops[0][0]
    # not before the watchdog time, and at the first check after it (steps are 5 ms)
    assert last + timeout < t_stop <= last + timeout + STEP + 1e-9
    # nothing but that stop while the stream is silent
    assert commands_between(base, t_stop - 1e-9, clock.now) == [(t_stop, 0.0, 0.0)]
    assert loop.trips[stream] == 1 and loop.stops == 1
    assert [e["event"] for e in loop.events] == ["stop"] and loop.events[0]["streams"] == [stream]

    streams.on[stream] = True
    back = clock.now
    streams.run_until(clock.now + 0.5)
    assert loop.events[-1]["event"] == "resume" and loop.resumes == 1
    moving = [(t, v, w) for t, v, w in base.commands if t > back and (v or w)]
    assert moving, "the robot drives again"
    # a fresh batch of 7 scans after the stream returned (scans dropped while stopped)
    first_call_after = next(c for c in loop.cycle.calls if c["times"][-1] > back)
    assert first_call_after["times"][0] > silent_from or stream != "scan"
    # acceleration from rest is bounded again: one nominal cycle of credit at most
    assert moving[0][1] <= RobotLimits().max_accel_mps2 * loop.nominal_period_s + 1e-12


def test_a_watchdog_stop_is_an_emergency_stop_where_the_base_has_one():
    loop, base, clock, streams = make_loop(base_cls=EstopBase)
    streams.run_until(clock.now + 1.0)
    assert base.estops == [] and any(v > 0 for _, v, _ in base.commands)
    streams.on["gyro"] = False
    last = streams.last["gyro"]
    streams.run_until(clock.now + 0.4)
    # E_STOP at the first check after the timeout, and no velocity command meanwhile
    assert len(base.estops) == 1 and last + 0.2 < base.estops[0] <= last + 0.2 + STEP + 1e-9
    assert commands_between(base, base.estops[0] - 1e-9, clock.now) == []
    assert loop.last_command == (0.0, 0.0) and loop.stops == 1
    streams.on["gyro"] = True
    streams.run_until(clock.now + 0.5)
    assert any(v > 0 for t, v, _ in base.commands if t > base.estops[0])  # VEL moves it again


def test_at_the_goal_the_stop_is_a_plain_one():
    loop, base, clock, streams = make_loop(FakeCycle(reached_at=5), base_cls=EstopBase)
    assert streams.run_until(clock.now + 3.0) == "reached"
    loop._shutdown()
    assert base.estops == [] and base.commands[-1][1:] == (0.0, 0.0)


def test_a_run_that_ends_while_driving_brakes_hard_before_closing():
    loop, base, clock, streams = make_loop(base_cls=EstopBase)
    streams.run_until(clock.now + 1.0)
    assert loop.last_command[0] > 0
    loop._shutdown()
    assert base.log[-2:] == [("estop",), ("close",)]


def test_a_cycle_that_rejects_its_input_brakes_hard():
    loop, base, clock, streams = make_loop(FakeCycle(fail_at=8), base_cls=EstopBase)
    streams.run_until(clock.now + 1.0)
    assert loop.cycle_errors == 1 and len(base.estops) == 1


def test_scans_without_a_single_distance_do_not_feed_the_watchdog():
    loop, base, clock, streams = make_loop()
    streams.run_until(clock.now + 1.0)
    streams.usable = False
    last = streams.last["scan"]
    streams.run_until(clock.now + 0.4)
    t_stop = next(t for t, v, w in base.commands if t > last and v == 0 and w == 0)
    assert last + 0.2 < t_stop <= last + 0.2 + STEP + 1e-9
    assert loop.unusable_scans > 20 and loop.trips["scan"] == 1


def test_each_cycle_gets_seven_scans_and_every_odometry_sample_once_in_order():
    loop, base, clock, streams = make_loop()
    t0 = loop.t_start
    # samples from before the task start are stale
    loop.push_gyro(RateSample(t0 - 0.5, (0.0, 0.0, 0.0)))
    loop.push_encoder(EncoderSample(t0, 1.0, 1.0))
    streams.run_until(clock.now + 2.0)
    calls = loop.cycle.calls
    assert len(calls) >= 20
    assert all(c["shape"] == (7, BEAMS) for c in calls)
    scan_t = np.concatenate([c["times"] for c in calls])
    assert np.all(np.diff(scan_t) > 0) and np.allclose(np.diff(scan_t), SCAN_DT)
    gyro_t = np.concatenate([c["gyro_t"] for c in calls if c["gyro_t"] is not None])
    enc_t = np.concatenate([c["encoder_t"] for c in calls if c["encoder_t"] is not None])
    for ts, period in ((gyro_t, GYRO_DT), (enc_t, ENC_DT)):
        assert ts[0] > t0 and np.all(np.diff(ts) > 0)
        np.testing.assert_allclose(np.diff(ts), period)
    # every sample up to the last cycle's hand-over was given
    assert len(gyro_t) >= int((calls[-1]["times"][-1] - t0) / GYRO_DT) - 1
    assert loop.stale_samples == 2
    assert loop.cycle.reset_args[0] == Pose() and loop.cycle.reset_args[2] == (3.0, 0.0)


def test_a_stop_that_does_not_get_through_is_sent_again_at_the_next_check():
    loop, base, clock, streams = make_loop()
    streams.run_until(clock.now + 1.0)
    failing = {"left": 1}
    inner = base.set_velocity

    def flaky(v, w):
        if (v, w) == (0.0, 0.0) and failing["left"]:
            failing["left"] -= 1
            base.commands.append((clock(), "lost", "lost"))
            raise ConnectionLost("fake: write failed")
        return inner(v, w)

    base.set_velocity = flaky
    streams.on["scan"] = False
    last = streams.last["scan"]
    streams.run_until(clock.now + 0.4)
    after = [c for c in base.commands if c[0] > last]
    assert after[0][1] == "lost" and after[1][1:] == (0.0, 0.0)
    assert after[1][0] - after[0][0] == pytest.approx(STEP)  # one check later
    assert loop.command_errors == 1 and "write failed" in loop.last_error
    assert len(after) == 2  # and only until it got through


def test_the_goal_stops_the_robot_and_ends_the_run():
    loop, base, clock, streams = make_loop(FakeCycle(reached_at=5))
    assert streams.run_until(clock.now + 3.0) == "reached"
    assert base.commands[-1][1:] == (0.0, 0.0)
    assert len(loop.cycle.calls) == 6


def test_an_exhausted_search_stops_the_robot_and_ends_the_run_as_failed():
    loop, base, clock, streams = make_loop(FakeCycle(gave_up_at=4))
    assert streams.run_until(clock.now + 3.0) == "gave_up"
    assert base.commands[-1][1:] == (0.0, 0.0)
    assert len(loop.cycle.calls) == 5
    from ptinav.nav.loop import EXIT_CODES

    assert EXIT_CODES["gave_up"] == 1


def test_a_cycle_that_rejects_its_input_stops_the_robot_and_the_loop_goes_on():
    loop, base, clock, streams = make_loop(FakeCycle(fail_at=8))
    streams.run_until(clock.now + 1.0)
    assert loop.cycle_errors == 1 and "not increasing" in loop.last_error
    t_fail = next(t for t, v, w in base.commands if v == 0 and w == 0 and t > loop.t_start)
    assert any(v > 0 for t, v, _ in base.commands if t > t_fail)


def test_a_backlog_of_scans_keeps_the_newest():
    loop, base, clock, streams = make_loop()
    for i in range(1, 16):  # 15 scans at once: two cycles behind
        loop.push_scan(scan_at(loop.t_start + i * SCAN_DT))
        loop.push_gyro(RateSample(loop.t_start + i * SCAN_DT, (0.0, 0.0, 0.0)))
        loop.push_encoder(EncoderSample(loop.t_start + i * SCAN_DT, 0.0, 0.0))
    clock.now = loop.t_start + 15 * SCAN_DT
    loop.step(clock.now)
    assert loop.backlog_dropped == 7
    np.testing.assert_allclose(loop.cycle.calls[0]["times"], loop.t_start + np.arange(8, 15) * SCAN_DT)


requests = st.tuples(
    st.one_of(st.floats(-100, 100), st.sampled_from([math.nan, math.inf, -math.inf])),
    st.one_of(st.floats(-100, 100), st.sampled_from([math.nan, math.inf])),
)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    cmds=st.lists(requests, min_size=5, max_size=40),
    v_max=st.floats(0.05, 1.5),
    w_max=st.floats(0.05, 2.0),
    a=st.floats(0.05, 2.0),
    alpha=st.floats(0.05, 4.0),
    silences=st.lists(st.floats(0.0, 0.6), min_size=0, max_size=3),
)
def test_commands_sent_never_exceed_the_limits(cmds, v_max, w_max, a, alpha, silences):
    limits = RobotLimits(v_max, w_max, a, alpha)
    loop, base, clock, streams = make_loop(FakeCycle(command=lambda i: cmds[i % len(cmds)]), limits=limits)
    streams.run_until(clock.now + 1.0)
    for s in silences:  # faults in between: stops, then resumptions
        streams.on["scan"] = False
        streams.run_until(clock.now + s)
        streams.on["scan"] = True
        streams.run_until(clock.now + 0.3)
    prev_t, prev = loop.t_start, (0.0, 0.0)
    for t, v, w in base.commands:
        assert math.isfinite(v) and math.isfinite(w)
        assert abs(v) <= v_max and abs(w) <= w_max
        if (v, w) != (0.0, 0.0):  # a stop is exempt from the acceleration bounds
            credit = min(t - prev_t, loop.nominal_period_s)
            assert abs(v - prev[0]) <= a * credit + 1e-12
            assert abs(w - prev[1]) <= alpha * credit + 1e-12
        assert round(v * 1000.0) / 1000.0 == v and math.radians(round(math.degrees(w))) == w
        prev_t, prev = t, (v, w)


@settings(max_examples=40, deadline=None)
@given(
    h=st.lists(st.floats(0.0, 6e5), min_size=72, max_size=72),
    yaw=st.floats(0.0, 2 * math.pi),
    gx=st.floats(-5, 5),
    gy=st.floats(-5, 5),
    v_max=st.floats(0.05, 0.5),
    w_max=st.floats(0.05, 1.0),
)
def test_steering_on_random_histograms_stays_inside_the_envelope(h, yaw, gx, gy, v_max, w_max):
    from ptinav.core import Steering, SteeringParams

    # a steering stage configured faster than the robot may go
    steering = Steering(
        SteeringParams(
            max_speed_mps=1.0, max_turn_rate_radps=2.0, max_accel_mps2=5.0, max_turn_accel_radps2=20.0
        )
    )
    limiter = CommandLimiter(RobotLimits(v_max, w_max, 0.5, 2.0), max_dt_s=0.0933)
    pose, prev, t = Pose(yaw=yaw), (0.0, 0.0), 0.0
    for k in range(6):
        c = steering.step(np.roll(np.asarray(h), k), pose, gx, gy, 0.0933)
        t += 0.0933
        v, w = limiter.limit(c.v_mps, c.omega_radps, t)
        assert abs(v) <= v_max and abs(w) <= w_max
        assert abs(v - prev[0]) <= 0.5 * 0.0933 + 1e-12 and abs(w - prev[1]) <= 2.0 * 0.0933 + 1e-12
        prev = (v, w)


# --- reader threads ----------------------------------------------------------------------


def test_a_reader_makes_timestamps_strictly_increasing():
    got = []
    stamps = iter([1.0, 1.0, 0.9, 2.0])

    def read(timeout):
        try:
            return SimpleNamespace(t_monotonic=next(stamps), rates_radps=(0.0, 0.0, 0.0))
        except StopIteration:
            time.sleep(timeout)
            raise DeviceTimeout("quiet") from None

    r = DeviceReader("gyro", None, read, rate_sample, got.append, read_timeout_s=0.01).start()
    deadline = time.monotonic() + 2.0
    while len(got) < 4 and time.monotonic() < deadline:
        time.sleep(0.01)
    r.stop()
    assert [s.t for s in got] == pytest.approx([1.0, 1.0 + 1e-6, 1.0 + 2e-6, 2.0], abs=1e-12)
    assert r.restamped == 2 and r.timeouts >= 1


# --- the whole loop with threaded fake devices -------------------------------------------


class FakeLaser:
    def __init__(self):
        self.t_next = time.monotonic()
        self.stall = None  # (start, end) monotonic
        self.lose_at = None
        self.opens = 0
        self.closes = 0
        self.sent = []

    def open(self):
        self.opens += 1
        self.t_next = time.monotonic()

    def read_scan(self, timeout_s):
        now = time.monotonic()
        if self.lose_at is not None and now >= self.lose_at:
            self.lose_at = None
            raise ConnectionLost("fake: port gone")
        if self.stall and self.stall[0] <= now < self.stall[1]:
            time.sleep(min(timeout_s, self.stall[1] - now))
            self.t_next = time.monotonic()
            raise DeviceTimeout("fake: stalled")
        wait = self.t_next - now
        if wait > timeout_s:
            time.sleep(timeout_s)
            raise DeviceTimeout("fake: nothing yet")
        if wait > 0:
            time.sleep(wait)
        t = time.monotonic()
        self.t_next = max(self.t_next + SCAN_DT, t)
        self.sent.append(t)
        return SimpleNamespace(
            t_monotonic=t,
            ranges_m=np.full(BEAMS, 2.0),
            valid=np.ones(BEAMS, bool),
            reflectivity=np.full(BEAMS, 80, dtype=np.uint8),
        )

    def close(self):
        self.closes += 1


class FakeGyro:
    def __init__(self, rates=(0.0, 0.0, 0.0)):
        self.closes = 0
        self.rates = np.array(rates, dtype=float)

    def open(self):
        pass

    def read(self, timeout_s):
        time.sleep(GYRO_DT)
        return SimpleNamespace(t_monotonic=time.monotonic(), rates_radps=self.rates.copy())

    def close(self):
        self.closes += 1


class FakeBase(RecordingBase):
    """Its wheels turn (1 cm per encoder sample) except before ``still_until``."""

    def __init__(self):
        super().__init__(time.monotonic)
        self.lock = threading.Lock()
        self.still_until = None

    def open(self):
        pass

    def read_encoders(self, timeout_s):
        time.sleep(min(timeout_s, ENC_DT))
        d = 0.0 if self.still_until is not None and time.monotonic() < self.still_until else 0.01
        return SimpleNamespace(t_monotonic=time.monotonic(), d_left_m=d, d_right_m=d)

    def set_velocity(self, v, w):
        with self.lock:
            return super().set_velocity(v, w)


def threaded_loop(gyro_rates=(0.0, 0.0, 0.0), **kw):
    kw.setdefault("task", TaskParams(gyro_calibration_s=0.0))
    laser, gyro, base = FakeLaser(), FakeGyro(gyro_rates), FakeBase()
    loop = NavigationLoop(laser, gyro, base, (5.0, 0.0), cycle=FakeCycle(), status=StatusLine(0), **kw)
    return loop, laser, gyro, base


def test_the_gyro_bias_measured_at_standstill_is_taken_off_every_sample():
    bias = (0.001, -0.002, 0.003)  # rad/s
    loop, laser, gyro, base = threaded_loop(
        bias, loop=LoopParams(status_rate_hz=0), task=TaskParams(gyro_calibration_s=0.4)
    )
    base.still_until = time.monotonic() + 0.6
    threading.Timer(1.4, loop.request_stop).start()
    t_begin = time.monotonic()
    result = loop.run()
    cal = result.gyro_calibration
    assert cal["used"] and not cal["robot_moved"] and cal["samples"] >= 30
    assert cal["bias_radps"] == pytest.approx(bias, abs=1e-12)
    assert cal["duration_s"] == pytest.approx(0.4, abs=0.05)
    assert loop.t_start - t_begin >= 0.4  # the task started after the calibration
    # nothing moved the robot meanwhile: its first command came after the start
    assert all(t >= loop.t_start for t, v, w in base.commands if v or w)
    calls = [c for c in loop.cycle.calls if c["gyro_rates"] is not None]
    assert calls and all(np.allclose(c["gyro_rates"], 0.0, atol=1e-12) for c in calls)


def test_a_robot_that_moves_during_the_gyro_calibration_keeps_a_zero_bias():
    loop, laser, gyro, base = threaded_loop(
        (0.01, 0.0, 0.0), loop=LoopParams(status_rate_hz=0), task=TaskParams(gyro_calibration_s=0.3)
    )
    threading.Timer(0.8, loop.request_stop).start()
    cal = loop.run().gyro_calibration
    assert cal["robot_moved"] and not cal["used"] and cal["bias_radps"] == [0.0, 0.0, 0.0]
    assert "the robot moved" in loop.last_error


@pytest.mark.parametrize(
    "sig, reason, code", [(signal.SIGTERM, "terminated", 143), (signal.SIGINT, "interrupted", 130)]
)
def test_a_signal_stops_the_motors_then_closes_every_device(sig, reason, code):
    loop, laser, gyro, base = threaded_loop()
    previous = signal.getsignal(sig)
    timer = threading.Timer(0.8, os.kill, (os.getpid(), sig))
    timer.start()
    try:
        result = loop.run()
    finally:
        timer.cancel()
    assert result.reason == reason and result.exit_code == code
    assert any(v > 0 for _, v, _ in base.commands), "it was driving when the signal came"
    close_at = base.log.index(("close",))
    assert base.log[close_at - 1] == ("velocity", 0.0, 0.0)  # v = w = 0, then close
    assert all(entry[0] != "velocity" for entry in base.log[close_at:])
    assert laser.closes == 1 and gyro.closes == 1 and base.closed
    assert not any(r.alive for r in loop.readers)
    assert signal.getsignal(sig) is previous  # the handler in place before the run is back


def test_a_laser_stall_stops_the_robot_until_scans_return():
    loop, laser, gyro, base = threaded_loop()
    start = time.monotonic()
    laser.stall = (start + 1.0, start + 1.5)
    threading.Timer(2.5, loop.request_stop).start()
    result = loop.run()
    assert result.reason == "stopped" and result.faults["scan_watchdog"] == 1
    before = [s for s in laser.sent if s < laser.stall[0]][-1]
    after = [s for s in laser.sent if s >= laser.stall[1]][0]
    stops = [(t, v, w) for t, v, w in base.commands if before < t and v == 0 and w == 0]
    t_stop = stops[0][0]
    assert t_stop > before + 0.2  # no early trip
    assert t_stop < laser.stall[1]  # stopped while the laser was silent
    assert [c for c in base.commands if t_stop < c[0] < after] == []
    assert any(v > 0 for t, v, _ in base.commands if t > after)


def test_a_lost_laser_port_is_reopened_and_driving_resumes():
    # reopening takes 0.35 s, longer than the scan watchdog
    loop, laser, gyro, base = threaded_loop(loop=LoopParams(reconnect_delay_s=0.35, status_rate_hz=0))
    laser.lose_at = time.monotonic() + 0.6
    threading.Timer(2.0, loop.request_stop).start()
    result = loop.run()
    lms_reader = next(r for r in loop.readers if r.name == "lms")
    assert lms_reader.errors == 1 and lms_reader.reconnects == 1
    assert laser.opens == 1 and laser.closes == 2  # closed to reopen, closed at the end
    assert result.faults["reconnects"] == 1
    assert result.faults["scan_watchdog"] == 1 and result.faults["resumes"] == 1


# --- a device lost for longer than device_lost_s ends the run ------------------------------


@pytest.mark.parametrize(
    "stream, device, what",
    [
        ("scan", "lms", "laser (LMS 200)"),
        ("gyro", "gyro", "gyro (VG700M)"),
        ("encoder", "robot", "robot (P3-DX)"),
    ],
)
def test_a_stream_silent_beyond_device_lost_s_ends_the_run_naming_the_device(stream, device, what):
    wd = WatchdogParams(device_lost_s=1.5)
    loop, base, clock, streams = make_loop(watchdog=wd, base_cls=EstopBase)
    streams.run_until(clock.now + 1.0)
    streams.on[stream] = False
    last = streams.last[stream]
    r = streams.run_until(clock.now + 3.0)
    t_end = streams.results[-1][0]
    assert r == "device_lost" and loop.result(r).exit_code == 3
    # at the first check after the limit, not before
    assert last + 1.5 < t_end <= last + 1.5 + STEP + 1e-9
    assert base.estops and base.estops[0] < t_end  # the watchdog had stopped the robot
    lost = loop.result(r).lost
    assert lost["device"] == device and lost["stream"] == stream and lost["also_silent"] == []
    assert lost["message"].startswith(f"{what}: lost, no ")
    assert "lost, no " in lost["message"] and "\n" not in lost["message"]
    assert loop.fault_counters()["last_error"] == lost["message"]
    assert loop.result(r).summary((3.0, 0.0))["device_lost"] == lost


def test_a_silence_shorter_than_device_lost_s_resumes_as_before():
    loop, base, clock, streams = make_loop(watchdog=WatchdogParams(device_lost_s=1.5))
    streams.run_until(clock.now + 1.0)
    streams.on["scan"] = False
    assert streams.run_until(clock.now + 1.4) is None
    streams.on["scan"] = True
    assert streams.run_until(clock.now + 3.0) is None
    assert loop.lost is None and loop.resumes == 1
    assert any(v > 0 for t, v, _ in base.commands if t > clock.now - 1.0)


def test_the_status_line_shows_the_fault_and_no_speed_the_base_did_not_take():
    loop, base, clock, streams = make_loop(watchdog=WatchdogParams(device_lost_s=2.0))
    streams.run_until(clock.now + 1.0)
    assert loop._status(clock.now).state == "driving"

    def dead(v, w):
        raise ConnectionLost("robot: not open")

    base.set_velocity = dead
    streams.on["encoder"] = False
    streams.run_until(clock.now + 1.0)
    st = loop._status(clock.now)
    assert st.state.startswith("FAULT no encoder: robot silent ") and st.state.endswith("/2 s")
    assert math.isnan(st.v) and math.isnan(st.omega)  # not the last speed that got through
    assert "FAULT" in st.line()


def test_a_device_lost_during_the_gyro_calibration_ends_the_run():
    loop, laser, gyro, base = threaded_loop(
        loop=LoopParams(status_rate_hz=0),
        task=TaskParams(gyro_calibration_s=30.0),
        watchdog=WatchdogParams(device_lost_s=0.6),
    )
    laser.stall = (time.monotonic() + 0.2, time.monotonic() + 60.0)
    timer = threading.Timer(10.0, loop.request_stop)
    timer.start()
    try:
        result = loop.run()
    finally:
        timer.cancel()
    assert result.reason == "device_lost" and result.exit_code == 3 and result.lost["device"] == "lms"
    assert "port open, nothing valid arrives" in result.lost["message"]
    assert laser.closes == 1 and base.closed


def test_a_port_that_does_not_come_back_ends_the_run_with_the_motors_stopped():
    loop, laser, gyro, base = threaded_loop(
        loop=LoopParams(reconnect_delay_s=0.1, status_rate_hz=0), watchdog=WatchdogParams(device_lost_s=0.8)
    )

    def refuse():
        raise ConnectionLost("fake: no such file")

    laser.lose_at = time.monotonic() + 0.6
    laser.open = refuse
    timer = threading.Timer(10.0, loop.request_stop)
    timer.start()
    try:
        result = loop.run()
    finally:
        timer.cancel()
    assert result.reason == "device_lost" and result.exit_code == 3
    assert result.lost["device"] == "lms" and "not reopened" in result.lost["cause"]
    assert "fake: no such file" in result.lost["message"]
    close_at = base.log.index(("close",))
    assert base.log[close_at - 1] == ("velocity", 0.0, 0.0)
    lms = next(r for r in loop.readers if r.name == "lms")
    assert lms.reconnect_failures >= 2
