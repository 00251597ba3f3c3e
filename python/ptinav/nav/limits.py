"""The last gate before the motors: every command is bounded by :class:`RobotLimits`.

The steering stage limits its own output, the P3-DX driver clamps to its
``VelocityLimits`` and the ARCOS firmware to SETV / SETRV; this gate does not rely on any
of them. A command leaves it

- finite (NaN or infinity becomes a stop),
- within |v| ≤ max_speed, |ω| ≤ max_turn_rate,
- within |Δv| ≤ max_accel·Δt and |Δω| ≤ max_turn_accel·Δt of the previous command,
  Δt = time since that command, at most one nominal cycle (so that a long pause, e.g. a
  fault, does not open a window for a jump),
- in the protocol's units: whole mm/s for VEL and whole deg/s for RVEL (P3OM ch. 6),
  rounded to the nearest unit that still satisfies the bounds, so that the driver's own
  rounding cannot step over a limit.

A stop (v = ω = 0) is exempt from the acceleration bounds: it is what the safety rules
send, at once (docs/robot.md, "Safety").
"""

from __future__ import annotations

import math
from typing import Optional, Tuple

from ptinav.nav.params import RobotLimits


def mmps_to_mps(n: int) -> float:
    """VEL units (mm/s) to m/s, computed as the P3-DX driver reports what it sent."""
    return n / 1000.0


def degps_to_radps(n: int) -> float:
    """RVEL units (deg/s) to rad/s, computed as the P3-DX driver reports what it sent."""
    return math.radians(n)


def _quantize(value: float, per_unit: float, to_si, lo: float, hi: float, previous: int) -> int:
    """The whole number of protocol units nearest ``value`` whose SI value lies in [lo, hi].

    ``to_si(previous)`` lies in [lo, hi], so stepping toward it always ends (at worst at
    the previous command itself).
    """
    n = int(round(value * per_unit))
    # exact in floating point: the value the driver will compute must satisfy the bounds
    while n > previous and to_si(n) > hi:
        n -= 1
    while n < previous and to_si(n) < lo:
        n += 1
    return n


class CommandLimiter:
    """Bound (v, ω) commands by :class:`RobotLimits`, with state (the previous command).

    Parameters
    ----------
    limits : RobotLimits
        The envelope.
    max_dt_s : float
        Longest Δt the acceleration bounds credit between two commands [s]: one nominal
        navigation cycle, K scan periods (the robot loop's ``nominal_period_s``, 7/75 s with
        the default ``NavigationParams``).
    """

    def __init__(self, limits: RobotLimits, max_dt_s: float) -> None:
        if not isinstance(limits, RobotLimits):
            raise ValueError("limits: expected a RobotLimits")
        if not (math.isfinite(max_dt_s) and max_dt_s > 0.0):
            raise ValueError("max_dt_s: must be a finite number > 0")
        self.limits = limits
        self.max_dt_s = float(max_dt_s)
        self._v_units = 0
        self._w_units = 0
        self._t: Optional[float] = None

    @property
    def last(self) -> Tuple[float, float]:
        """The previous command (v [m/s], ω [rad/s])."""
        return mmps_to_mps(self._v_units), degps_to_radps(self._w_units)

    def limit(self, v_mps: float, omega_radps: float, t: float) -> Tuple[float, float]:
        """The command to send at time ``t`` [s] for the request (v [m/s], ω [rad/s])."""
        v, w = float(v_mps), float(omega_radps)
        if not (math.isfinite(v) and math.isfinite(w)):
            return self.stop(t)
        lim = self.limits
        dt = self.max_dt_s if self._t is None else min(max(0.0, t - self._t), self.max_dt_s)
        v_prev, w_prev = self.last
        v_lo = max(-lim.max_speed_mps, v_prev - lim.max_accel_mps2 * dt)
        v_hi = min(lim.max_speed_mps, v_prev + lim.max_accel_mps2 * dt)
        w_lo = max(-lim.max_turn_rate_radps, w_prev - lim.max_turn_accel_radps2 * dt)
        w_hi = min(lim.max_turn_rate_radps, w_prev + lim.max_turn_accel_radps2 * dt)
        v = min(v_hi, max(v_lo, v))
        w = min(w_hi, max(w_lo, w))
        self._v_units = _quantize(v, 1000.0, mmps_to_mps, v_lo, v_hi, self._v_units)
        self._w_units = _quantize(w, 180.0 / math.pi, degps_to_radps, w_lo, w_hi, self._w_units)
        self._t = float(t)
        return self.last

    def stop(self, t: float) -> Tuple[float, float]:
        """Record a stop at time ``t`` [s]; returns (0, 0)."""
        self._v_units = self._w_units = 0
        self._t = float(t)
        return 0.0, 0.0
