"""Parameters of the real-time loop: the robot's velocity envelope, the watchdogs, and
the loop's own housekeeping (docs/robot.md, docs/configuration.md).

Like the core's parameter groups these are frozen dataclasses with in-line defaults and
units in their names; ``ptinav.config`` builds its ``[limits]``, ``[watchdog]`` and
``[loop]`` sections from their fields, so each default lives here and nowhere else.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, fields


def _check_bounds(obj, bounds) -> None:
    """``bounds``: (field, lo, hi) triples, inclusive."""
    name = type(obj).__name__
    for field_name, lo, hi in bounds:
        v = getattr(obj, field_name)
        if not lo <= v <= hi:
            raise ValueError(f"{name}.{field_name}: must lie in [{lo:g}, {hi:g}], got {v!r}")


def _check_fields(obj, positive=(), non_negative=()) -> None:
    name = type(obj).__name__
    for f in fields(obj):
        v = getattr(obj, f.name)
        if isinstance(v, bool) or not isinstance(v, numbers.Real) or not math.isfinite(v):
            raise ValueError(f"{name}.{f.name}: must be a finite number, got {v!r}")
    for field_name in positive:
        if not getattr(obj, field_name) > 0.0:
            raise ValueError(f"{name}.{field_name}: must be > 0, got {getattr(obj, field_name)!r}")
    for field_name in non_negative:
        if not getattr(obj, field_name) >= 0.0:
            raise ValueError(f"{name}.{field_name}: must be >= 0, got {getattr(obj, field_name)!r}")


@dataclass(frozen=True)
class RobotLimits:
    """The velocity envelope every command sent to the robot stays inside.

    The loop clamps each steering command to these bounds before it is written, and the
    P3-DX driver clamps again (and passes the speeds to the robot as SETV / SETRV). The
    steering stage has limits of its own (``SteeringParams``); with the defaults they lie
    inside this envelope, so the envelope only acts when something is misconfigured.

    Attributes
    ----------
    max_speed_mps : float
        Largest |v| [m/s] (default 0.5).
    max_turn_rate_radps : float
        Largest |ω| [rad/s] (default 60°/s).
    max_accel_mps2 : float
        Largest |Δv| per second between consecutive commands [m/s²] (default 0.5). A stop
        (v = ω = 0 after a fault, Ctrl-C or at the goal) is exempt: it is sent at once and
        the robot's own deceleration brakes it.
    max_turn_accel_radps2 : float
        Largest |Δω| per second between consecutive commands [rad/s²] (default 120°/s²;
        stops exempt as above).
    """

    max_speed_mps: float = 0.5
    max_turn_rate_radps: float = math.radians(60.0)
    max_accel_mps2: float = 0.5
    max_turn_accel_radps2: float = math.radians(120.0)

    def __post_init__(self) -> None:
        _check_fields(self, positive=[f.name for f in fields(self)])
        # the P3-DX's absolute maxima (ARIA p3dx-sh.p: 2200 mm/s, 500 °/s); the accelerations
        # far beyond what its motors give
        _check_bounds(
            self,
            (
                ("max_speed_mps", 0.0, 2.2),
                ("max_turn_rate_radps", 0.0, math.radians(500.0)),
                ("max_accel_mps2", 0.0, 20.0),
                ("max_turn_accel_radps2", 0.0, 100.0),
            ),
        )


@dataclass(frozen=True)
class WatchdogParams:
    """Silences that stop the robot (docs/robot.md, "Safety").

    When any of these is exceeded the loop sends an emergency stop (the P3-DX's E_STOP) at
    once and runs no navigation cycle until every stream is live again; the P3-DX driver keeps sending PULSE, so the
    robot stays connected and resumes as soon as data returns.

    Attributes
    ----------
    scan_timeout_s : float
        Longest time without a valid scan (complete, CRC-checked, at least one distance)
        [s] (default 0.2: 15 scan periods of the LMS 200).
    gyro_timeout_s : float
        Longest time without a gyro sample [s] (default 0.2: 20 periods at 100 Hz).
    encoder_timeout_s : float
        Longest time without an encoder packet [s] (default 0.5: 5 periods of the P3-DX's
        100 ms SIP cycle).
    device_lost_s : float
        Longest time a stream may stay silent (its port gone and not reopened, or nothing
        valid arriving) before the device counts as lost and the run ends: motors
        stopped where the base still answers, a one-line message naming the device,
        metrics written, exit status 3 (default 3.0: a closed port is retried every
        ``LoopParams.reconnect_delay_s`` and the laser's start-up at 9600 baud takes about
        a second). It must exceed every stream timeout above; at most 600 s.
    """

    scan_timeout_s: float = 0.2
    gyro_timeout_s: float = 0.2
    encoder_timeout_s: float = 0.5
    device_lost_s: float = 3.0

    def __post_init__(self) -> None:
        _check_fields(self, positive=[f.name for f in fields(self)])
        for f in fields(self):
            if getattr(self, f.name) > 600.0:
                raise ValueError(f"WatchdogParams.{f.name}: at most 600 s, got {getattr(self, f.name)!r}")
        longest = max(self.scan_timeout_s, self.gyro_timeout_s, self.encoder_timeout_s)
        if not self.device_lost_s > longest:
            raise ValueError(
                f"WatchdogParams.device_lost_s: must exceed every stream timeout "
                f"({longest!r} s), got {self.device_lost_s!r}"
            )


@dataclass(frozen=True)
class LoopParams:
    """Housekeeping of the real-time loop.

    Attributes
    ----------
    status_rate_hz : float
        Updates of the status line per second [Hz] (default 4; 0 turns it off).
    reconnect_delay_s : float
        Pause between attempts to reopen a device whose port went away [s] (default 0.5).
    read_timeout_s : float
        Longest a reader thread blocks in one device read [s] (default 0.05); it bounds
        how fast the threads notice a stop request.
    time_limit_s : float
        Give up the task (stop, exit status 1) after this long [s] (default 0: no limit).
    """

    status_rate_hz: float = 4.0
    reconnect_delay_s: float = 0.5
    read_timeout_s: float = 0.05
    time_limit_s: float = 0.0

    def __post_init__(self) -> None:
        _check_fields(
            self,
            positive=("reconnect_delay_s", "read_timeout_s"),
            non_negative=("status_rate_hz", "time_limit_s"),
        )
        # each sizes the loop's work per second (status lines, wake-ups, reopen attempts)
        # or a run's length (and so its metrics)
        _check_bounds(
            self,
            (
                ("status_rate_hz", 0.0, 100.0),
                ("reconnect_delay_s", 0.01, 60.0),
                ("read_timeout_s", 0.001, 1.0),
                ("time_limit_s", 0.0, 1e6),
            ),
        )
