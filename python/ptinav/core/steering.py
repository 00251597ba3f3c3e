"""Stage 7: steering from the PTI histogram, a VFH+-style method (paper §6, ref. [14]).

Hysteresis turns the histogram into free and blocked sectors; circular runs of free
sectors are the candidate valleys; the cheapest candidate direction (closest to the
target, the current yaw and the previous heading) is the heading; v and ω follow with
their limits. See docs/steering.md for every rule and the derivation of the defaults.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from ptinav import _core
from ptinav.core._checks import float_array
from ptinav.core.sensor_model import Pose


@dataclass(frozen=True)
class SteeringParams:
    """Parameters of the steering stage (defaults: P3-DX, 55-cell window of 80 mm).

    Attributes
    ----------
    sectors : int
        Sectors of the histogram (72).
    threshold_low, threshold_high : float
        τ_low < τ_high [TI²·m]: a blocked sector frees below τ_low, a free one blocks
        above τ_high (defaults 1.3e5 and 1.45e5: a window full of TI 47.5 and 50.2, slopes
        of 12.4° and 13.2° head-on; they assume the navigator's histogram, with
        ``equalize_sectors=True``; see docs/steering.md).
    wide_valley_sectors : int
        s_max: a valley wider than this is wide (16 sectors, 80°).
    target_weight, yaw_weight, previous_weight : float
        μ1, μ2, μ3 of the cost g [1/rad]; μ1 > μ2 + μ3 (5, 2, 2).
    max_speed_mps : float
        v_max [m/s] (0.4).
    stop_pti : float
        h_m [TI²·m]: v = v_max·(1 − min(h_c, h_m)/h_m) (1.65e5: a window full of 14°, the
        P3-DX's grade limit).
    max_turn_rate_radps : float
        ω_max [rad/s] (40°/s).
    max_accel_mps2 : float
        a_max [m/s²]: |Δv| ≤ a_max·dt (0.3).
    max_turn_accel_radps2 : float
        α_max [rad/s²]: |Δω| ≤ α_max·dt (100°/s²).
    heading_gain_per_s : float
        k [1/s]: ω = k·angle_diff(heading, yaw) before clamping (1.5).
    turn_in_place_rad : float
        Heading error above which v → 0 [rad] (60°).
    pivot_speed_mps : float
        Such a turn in place starts once the previous speed command has fallen to this
        [m/s] (0.05); until then ω → 0 and the robot brakes straight.
    goal_tolerance_m : float
        Goal reached within this distance [m] (0.3).
    slowdown_radius_m : float
        v ≤ v_max·d/r within this distance d of the goal [m] (0.8; 0 disables).
    blocked_turn_rate_radps : float
        In-place turn toward the least-blocked sector while no sector is free [rad/s]
        (10°/s; 0 just stops).
    max_climb_rad : float
        Climb guard [rad] (12.5°): on the plane the robot stands on (its estimated roll
        and pitch), a sector in which it would climb more steeply than this is blocked
        (0 disables).
    climb_hysteresis_rad : float
        A guarded sector stays blocked until its climb falls this far below
        ``max_climb_rad`` [rad] (1°: the attitude jitters by about that on rough ground).
    """

    sectors: int = 72
    threshold_low: float = 1.3e5
    threshold_high: float = 1.45e5
    wide_valley_sectors: int = 16
    target_weight: float = 5.0
    yaw_weight: float = 2.0
    previous_weight: float = 2.0
    max_speed_mps: float = 0.4
    stop_pti: float = 1.65e5
    max_turn_rate_radps: float = math.radians(40.0)
    max_accel_mps2: float = 0.3
    max_turn_accel_radps2: float = math.radians(100.0)
    heading_gain_per_s: float = 1.5
    turn_in_place_rad: float = math.radians(60.0)
    pivot_speed_mps: float = 0.05
    goal_tolerance_m: float = 0.3
    slowdown_radius_m: float = 0.8
    blocked_turn_rate_radps: float = math.radians(10.0)
    max_climb_rad: float = math.radians(12.5)
    climb_hysteresis_rad: float = math.radians(1.0)

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if f.type == "int":
                if not isinstance(v, (int, np.integer)) or isinstance(v, bool):
                    raise ValueError(f"SteeringParams.{f.name}: must be an integer")
            elif (
                not isinstance(v, (int, float, np.floating, np.integer))
                or isinstance(v, bool)
                or not math.isfinite(v)
            ):
                raise ValueError(f"SteeringParams.{f.name}: must be a finite number")
        if isinstance(self.sectors, (int, np.integer)) and not 1 <= self.sectors <= 3600:
            raise ValueError(f"SteeringParams.sectors: must be an integer in 1 … 3600, got {self.sectors!r}")
        try:
            _core.validate_steering_params(self._native())
        except ValueError as exc:
            raise ValueError(str(exc)) from None

    def _native(self) -> _core._SteeringParams:
        p = _core._SteeringParams()
        for f in fields(self):
            setattr(p, f.name, getattr(self, f.name))
        return p


@dataclass(frozen=True)
class SteeringCommand:
    """One steering decision and what a plot needs to show it.

    Attributes
    ----------
    v_mps : float
        Linear velocity command [m/s], 0 … v_max.
    omega_radps : float
        Turn rate command, counter-clockwise positive [rad/s].
    heading_rad : float
        Chosen heading in [0, 2π) [rad] (the current yaw when the goal is reached).
    target_direction_rad : float
        Bearing of the goal in [0, 2π) [rad].
    distance_to_goal_m : float
        [m].
    heading_pti : float
        h of the sector holding the heading [TI²·m].
    reached : bool
        Within the goal tolerance: v = ω = 0.
    blocked : bool
        No free sector: v = 0 (turning slowly in place toward the least-blocked sector).
    pivot_blocked : bool
        A turn in place was held back (ω = 0): the circle the body would sweep is unseen
        or rough (docs/clearance.md).
    gave_up : bool
        The navigator's search (docs/search.md) is exhausted: v = ω = 0, the task failed.
    winning_valley : int
        Index into ``valleys``, −1 when none.
    winning_valley_start, winning_valley_end : int
        Border sectors of the winning valley, −1 when none.
    valleys : tuple of (int, int)
        Candidate valleys as (start, end) sectors, counter-clockwise and inclusive.
    blocked_sectors : numpy.ndarray of bool, shape (sectors,)
        Binary histogram after hysteresis and the climb guard.
    candidate_headings_rad : numpy.ndarray
        Every candidate direction that was costed [rad].
    threshold_low, threshold_high : float
        τ_low and τ_high used [TI²·m].
    climb_guard_sectors : int
        Sectors the climb guard blocked that the PTI left free.
    clearance_sectors : int
        Sectors the corridor check blocked that the PTI and the climb guard left free.
    free_distance_m : float
        The corridor check's free distance along the yaw [m]; −1 without the check.
    """

    v_mps: float
    omega_radps: float
    heading_rad: float
    target_direction_rad: float
    distance_to_goal_m: float
    heading_pti: float
    reached: bool
    blocked: bool
    winning_valley: int
    winning_valley_start: int
    winning_valley_end: int
    valleys: tuple
    blocked_sectors: np.ndarray
    candidate_headings_rad: np.ndarray
    threshold_low: float
    threshold_high: float
    climb_guard_sectors: int = 0
    clearance_sectors: int = 0
    free_distance_m: float = -1.0
    gave_up: bool = False
    pivot_blocked: bool = False

    @classmethod
    def _from_native(cls, c) -> "SteeringCommand":
        return cls(
            v_mps=c.v_mps,
            omega_radps=c.omega_radps,
            heading_rad=c.heading_rad,
            target_direction_rad=c.target_direction_rad,
            distance_to_goal_m=c.distance_to_goal_m,
            heading_pti=c.heading_pti,
            reached=c.reached,
            blocked=c.blocked,
            winning_valley=c.winning_valley,
            winning_valley_start=c.winning_valley_start,
            winning_valley_end=c.winning_valley_end,
            valleys=tuple(tuple(v) for v in c.valleys),
            blocked_sectors=np.asarray(c.blocked_sectors, dtype=bool),
            candidate_headings_rad=np.asarray(c.candidate_headings_rad, dtype=np.float64),
            threshold_low=c.threshold_low,
            threshold_high=c.threshold_high,
            climb_guard_sectors=int(c.climb_guard_sectors),
            clearance_sectors=int(c.clearance_sectors),
            free_distance_m=float(c.free_distance_m),
            gave_up=bool(c.gave_up),
            pivot_blocked=bool(c.pivot_blocked),
        )


class Steering:
    """VFH+-style steering with state (hysteresis, previous heading, previous command).

    Parameters
    ----------
    params : SteeringParams, optional
    """

    def __init__(self, params: SteeringParams | None = None):
        self.params = SteeringParams() if params is None else params
        if not isinstance(self.params, SteeringParams):
            raise ValueError("params: expected a SteeringParams")
        self._impl = _core._Steering(self.params._native())

    def step(self, h, pose: Pose, goal_x: float, goal_y: float, dt: float) -> SteeringCommand:
        """One decision.

        Parameters
        ----------
        h : array_like, shape (sectors,)
            PTI histogram [TI²·m], finite and ≥ 0.
        pose : Pose
            Robot pose; x, y [m], yaw [rad], and roll and pitch [rad] for the climb guard.
        goal_x, goal_y : float
            Goal in the navigation frame [m].
        dt : float
            Time since the previous step [s], > 0.
        """
        hist = float_array("h", h, ndim=1, shape=(self.params.sectors,), finite=True)
        if np.any(hist < 0.0):
            raise ValueError("h: PTIs must be >= 0")
        vals = {
            "pose.x": pose.x,
            "pose.y": pose.y,
            "pose.yaw": pose.yaw,
            "pose.roll": pose.roll,
            "pose.pitch": pose.pitch,
            "goal_x": goal_x,
            "goal_y": goal_y,
            "dt": dt,
        }
        for name, v in vals.items():
            if not math.isfinite(float(v)):
                raise ValueError(f"{name}: must be finite")
        if float(dt) <= 0.0:
            raise ValueError("dt: must be > 0")
        c = self._impl.step(
            hist,
            float(pose.x),
            float(pose.y),
            float(pose.yaw),
            float(goal_x),
            float(goal_y),
            float(dt),
            float(pose.roll),
            float(pose.pitch),
        )
        return SteeringCommand._from_native(c)

    def reset(self) -> None:
        """Forget the hysteresis state, the previous heading and the previous command."""
        self._impl.reset()


def find_valleys(blocked) -> list[tuple[int, int]]:
    """Circular runs of free sectors of a binary histogram as (start, end) pairs."""
    b = np.asarray(blocked)
    if b.ndim != 1 or (b.dtype != np.bool_ and b.dtype.kind not in "iu"):
        raise ValueError("blocked: expected a 1-D array of booleans")
    return [tuple(v) for v in _core.find_valleys((b != 0).astype(np.uint8).tolist())]
