"""The Pioneer P3-DX on 2.5-D terrain, with wheel encoders and a 3-axis rate gyro
(docs/simulator.md, "P3-DX model").

Kinematics: a differential drive with speed and acceleration limits; the commanded (v, ω)
are the speed of the axle midpoint along the surface and the turn rate about the body z
axis. Attitude and height come from the terrain under the wheels at every step: each of
the two drive wheels and the rear caster is a circle resting on the terrain profile along
its rolling direction, and the body's z, roll and pitch follow from the three wheel
centres. Physical limits: a wheel that would have to climb a step higher than
``max_step_m``, or a body that would touch the terrain, is a collision; climbing a grade
steeper than ``max_grade_rad`` stalls; roll or pitch beyond ``tip_angle_rad`` tips the
robot over. Sensors: quantised wheel-encoder ticks with slip noise, and body-frame
(REP-103) angular rates with bias and white noise.

The true pose is always available for evaluation. :class:`ptinav.frames.NavFrame`
converts between the world frame and the navigation frame n, which is the body frame at
the start (docs/conventions.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Optional, Tuple

import numpy as np

from ptinav import _core, p3dx_geometry as geometry
from ptinav.core.navigation_cycle import ScanLayout
from ptinav.core.sensor_model import Pose
from ptinav.frames import NavFrame, wrap_2pi
from ptinav.sim.terrain import Terrain

__all__ = [
    "EncoderSamples",
    "GyroSamples",
    "P3dxModel",
    "P3dxParams",
    "StepResult",
]


# --- parameters -------------------------------------------------------------------------


@dataclass(frozen=True)
class P3dxParams:
    """Parameters of the P3-DX model (sources in docs/simulator.md).

    Attributes
    ----------
    wheel_diameter_m : float
        Drive wheels [m] (0.195; the body origin is a radius, 0.0975 m, above the ground).
    track_width_m : float
        Distance between the drive wheels' mid-planes [m] (0.33): where the wheels stand
        on the terrain (:data:`ptinav.p3dx_geometry.TRACK_WIDTH_M`).
    kinematic_track_m : float
        Wheel-speed difference per turn rate [m/rad] (2 / DiffConvFactor = 0.357 m,
        :data:`ptinav.p3dx_geometry.KINEMATIC_TRACK_M`): the wheels' rolled distances
        (encoders) and the emergency stop's turn-rate braking follow it.
    body_length_m, body_width_m : float
        Footprint of the body [m] (0.455 × 0.381).
    body_front_m : float
        How far the body reaches ahead of the axle [m] (0.19; the rest is behind it).
    ground_clearance_m : float
        Underside of the body above the wheels' contact plane [m] (0.06).
    overhang_chamfer_rad : float
        The underside rises at this angle ahead of the wheels and behind the caster [rad]
        (30°), so that a ramp's foot does not count as a collision.
    caster_x_m : float
        Rear caster's contact ahead of the axle [m] (−0.20).
    caster_diameter_m : float
        Rear caster [m] (0.075).
    max_speed_m_s, max_turn_rate_rad_s : float
        Speed limits (1.2 m/s, 300°/s).
    accel_m_s2, turn_accel_rad_s2 : float
        Acceleration limits (0.3 m/s², 100°/s²).
    estop_decel_m_s2 : float
        Deceleration of each wheel during an emergency stop (ARCOS E_STOP, which
        "overrides deceleration") [m/s²] (2.0; an assumption, not a manual's figure: about
        0.2 g, well inside the grip of rubber tyres). The turn rate brakes at this divided
        by half the kinematic track.
    max_step_m : float
        Highest step a wheel climbs [m] (0.025).
    max_grade_rad : float
        Steepest grade climbed along the motion [rad] (atan 0.25 ≈ 14°). The grade is the
        least-squares slope of the terrain along the heading over the body's length, so
        that roughness under the small caster does not count as a grade.
    tip_angle_rad : float
        Roll or pitch beyond which the robot tips over [rad] (25°).
    halt_on_event : bool
        After a collision, a stall or tipping, the robot moves no more (True).
    max_substep_s : float
        Longest internal integration step [s] (one per LMS scan: the default of
        ``ScanLayout.scan_period_s``, 1/75).
    encoder_ticks_per_rev : float
        Encoder ticks per wheel revolution (500-line quadrature encoder × 4 × gear 38.3).
    encoder_rate_hz : float
        Encoder samples per second (10: the P3-DX's 100 ms SIP cycle).
    slip_noise_m_sqrt_m : float
        Random wheel slip: σ of a wheel's distance error grows as k·√distance [m/√m]
        (0.003).
    encoder_scale_std : float
        σ of each wheel's constant relative scale error (effective diameter), drawn once
        (0: none).
    gyro_rate_hz : float
        Gyro samples per second (100).
    gyro_noise_density : float
        Angle random walk [rad/s/√Hz] (0.4°/√h, a 3-axis fibre-optic unit).
    gyro_bias_std_rad_s : float
        σ of each axis' constant bias, drawn once [rad/s] (20°/h).
    gyro_bias_walk : float
        Bias random walk [rad/s/√s] (0: a constant bias).
    """

    wheel_diameter_m: float = geometry.WHEEL_DIAMETER_M
    track_width_m: float = geometry.TRACK_WIDTH_M
    kinematic_track_m: float = geometry.KINEMATIC_TRACK_M
    body_length_m: float = 0.455
    body_width_m: float = 0.381
    body_front_m: float = 0.19
    ground_clearance_m: float = 0.06
    overhang_chamfer_rad: float = math.radians(30.0)
    caster_x_m: float = -0.20
    caster_diameter_m: float = 0.075
    max_speed_m_s: float = 1.2
    max_turn_rate_rad_s: float = math.radians(300.0)
    accel_m_s2: float = geometry.TRANS_ACCEL_MPS2
    turn_accel_rad_s2: float = geometry.ROT_ACCEL_RADPS2
    estop_decel_m_s2: float = 2.0
    max_step_m: float = 0.025
    max_grade_rad: float = math.atan(0.25)
    tip_angle_rad: float = math.radians(25.0)
    halt_on_event: bool = True
    max_substep_s: float = ScanLayout.scan_period_s
    encoder_ticks_per_rev: float = 500 * 4 * 38.3
    encoder_rate_hz: float = 10.0
    slip_noise_m_sqrt_m: float = 0.003
    encoder_scale_std: float = 0.0
    gyro_rate_hz: float = 100.0
    gyro_noise_density: float = math.radians(0.4) / 60.0
    gyro_bias_std_rad_s: float = math.radians(20.0) / 3600.0
    gyro_bias_walk: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name == "halt_on_event":
                if not isinstance(v, bool):
                    raise ValueError(f"P3dxParams.halt_on_event: must be true or false, got {v!r}")
                continue
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"P3dxParams.{f.name}: must be a finite number, got {v!r}")
        positive = (
            "wheel_diameter_m",
            "track_width_m",
            "kinematic_track_m",
            "body_length_m",
            "body_width_m",
            "ground_clearance_m",
            "caster_diameter_m",
            "max_speed_m_s",
            "max_turn_rate_rad_s",
            "accel_m_s2",
            "turn_accel_rad_s2",
            "estop_decel_m_s2",
            "max_step_m",
            "max_grade_rad",
            "tip_angle_rad",
            "max_substep_s",
            "encoder_ticks_per_rev",
            "encoder_rate_hz",
            "gyro_rate_hz",
        )
        for name in positive:
            if not getattr(self, name) > 0.0:
                raise ValueError(f"P3dxParams.{name}: must be > 0, got {getattr(self, name)!r}")
        for name in (
            "slip_noise_m_sqrt_m",
            "encoder_scale_std",
            "gyro_noise_density",
            "gyro_bias_std_rad_s",
            "gyro_bias_walk",
        ):
            if getattr(self, name) < 0.0:
                raise ValueError(f"P3dxParams.{name}: must be ≥ 0, got {getattr(self, name)!r}")
        # rates and steps that size the simulation's work (and its logs) per simulated second
        for name, lo, hi in (
            ("gyro_rate_hz", 1.0, 1000.0),
            ("encoder_rate_hz", 1.0, 1000.0),
            ("max_substep_s", 1e-4, 0.1),
            ("encoder_ticks_per_rev", 1.0, 1e8),
            ("max_speed_m_s", 0.0, 10.0),
            ("max_turn_rate_rad_s", 0.0, 100.0),
        ):
            v = getattr(self, name)
            if not lo <= v <= hi:
                raise ValueError(f"P3dxParams.{name}: must lie in [{lo:g}, {hi:g}], got {v!r}")
        for f in fields(self):
            v = getattr(self, f.name)
            if not isinstance(v, bool) and f.name != "encoder_ticks_per_rev" and abs(v) > 1e4:
                raise ValueError(f"P3dxParams.{f.name}: must be at most 1e4 in magnitude, got {v!r}")
        if not 0.0 < self.body_front_m < self.body_length_m:
            raise ValueError("P3dxParams.body_front_m: must lie between 0 and body_length_m")
        if not -(self.body_length_m - self.body_front_m) <= self.caster_x_m < 0.0:
            raise ValueError("P3dxParams.caster_x_m: the caster must sit behind the axle, under the body")
        if self.caster_diameter_m > self.wheel_diameter_m:
            raise ValueError("P3dxParams.caster_diameter_m: must not exceed wheel_diameter_m")
        if not 0.0 <= self.overhang_chamfer_rad < math.pi / 2:
            raise ValueError("P3dxParams.overhang_chamfer_rad: must lie in [0, 90°)")
        if self.max_grade_rad >= math.pi / 2 or self.tip_angle_rad >= math.pi / 2:
            raise ValueError("P3dxParams.max_grade_rad and tip_angle_rad: must be below 90°")

    @property
    def wheel_radius_m(self) -> float:
        """Drive-wheel radius: the body origin's height above the ground contact [m]."""
        return 0.5 * self.wheel_diameter_m

    @property
    def ticks_per_m(self) -> float:
        """Encoder ticks per metre of wheel travel."""
        return self.encoder_ticks_per_rev / (math.pi * self.wheel_diameter_m)

    @property
    def geometric_centre_x_m(self) -> float:
        """x of the footprint's centre (the RGC) in the body frame [m]."""
        return self.body_front_m - 0.5 * self.body_length_m


# --- outputs ----------------------------------------------------------------------------


@dataclass(frozen=True)
class GyroSamples:
    """Rate-gyro samples.

    Attributes
    ----------
    t : numpy.ndarray, float64[k]
        Sample times [s].
    rates : numpy.ndarray, float64[k, 3]
        Body angular rates (about body x, y, z; REP-103) [rad/s], with bias and noise.
    """

    t: np.ndarray
    rates: np.ndarray


@dataclass(frozen=True)
class EncoderSamples:
    """Wheel-encoder samples.

    Attributes
    ----------
    t : numpy.ndarray, float64[k]
        Sample times [s].
    left, right : numpy.ndarray, int64[k]
        Cumulative encoder ticks since the start (forward positive).
    """

    t: np.ndarray
    left: np.ndarray
    right: np.ndarray


@dataclass(frozen=True)
class StepResult:
    """What one call of :meth:`P3dxModel.step` produced.

    Attributes
    ----------
    t : float
        Time at the end of the step [s].
    pose : Pose
        True world pose at the end of the step.
    v, omega : float
        Actual speed [m/s] and turn rate about the body z axis [rad/s].
    gyro : GyroSamples
        Gyro samples that fell into the step.
    encoders : EncoderSamples
        Encoder samples that fell into the step.
    collided, stalled, tipped : bool
        The robot's event flags (latched since the start).
    """

    t: float
    pose: Pose
    v: float
    omega: float
    gyro: GyroSamples
    encoders: EncoderSamples
    collided: bool
    stalled: bool
    tipped: bool


def _approach(current: float, target: float, max_change: float) -> float:
    return current + max(-max_change, min(max_change, target - current))


class P3dxModel:
    """A P3-DX driving over a :class:`Terrain`.

    Parameters
    ----------
    terrain : Terrain
        The world.
    start_xy : (float, float)
        World position of the body origin (axle midpoint) at the start [m].
    start_yaw : float
        Heading at the start [rad] from +x, counter-clockwise.
    params : P3dxParams
        Robot, limits and sensor model.
    seed : int, numpy.random.Generator or None
        Source of the sensor noise.
    t0 : float
        Time at the start [s].

    Raises
    ------
    ValueError
        If the robot does not fit at the start (off the terrain, on a step, or touching it).
    """

    def __init__(
        self,
        terrain: Terrain,
        start_xy,
        start_yaw: float,
        params: P3dxParams = P3dxParams(),
        seed=None,
        t0: float = 0.0,
    ):
        if not isinstance(terrain, Terrain):
            raise ValueError("terrain: expected a ptinav.sim.Terrain")
        if not isinstance(params, P3dxParams):
            raise ValueError("params: expected a P3dxParams")
        x0, y0 = (float(v) for v in start_xy)
        if not (math.isfinite(x0) and math.isfinite(y0) and math.isfinite(start_yaw)):
            raise ValueError("start_xy, start_yaw: must be finite")
        self.terrain = terrain
        self.params = params
        self.rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        p = params
        self._res = terrain.resolution_m
        self._r_w = p.wheel_radius_m
        self._r_c = 0.5 * p.caster_diameter_m
        # Sample offsets along each wheel's rolling direction, at most half a raster apart.
        self._d_w = np.linspace(-self._r_w, self._r_w, 2 * math.ceil(self._r_w / (0.5 * self._res)) + 1)
        self._d_c = np.linspace(-self._r_c, self._r_c, 2 * math.ceil(self._r_c / (0.5 * self._res)) + 1)
        self._drop_w = self._r_w - np.sqrt(np.maximum(self._r_w**2 - self._d_w**2, 0.0))
        self._drop_c = self._r_c - np.sqrt(np.maximum(self._r_c**2 - self._d_c**2, 0.0))
        half = 0.5 * p.track_width_m
        nw = self._d_w.shape[0]
        # Wheel and caster centres in the body frame, and the lower rims of their discs
        # (in each disc's plane, spanned by the body x and z axes): rim = centre + d·x_b − s·z_b.
        self._centres_b = np.array(
            [[0.0, half, 0.0], [0.0, -half, 0.0], [p.caster_x_m, 0.0, self._r_c - self._r_w]]
        )
        self._rim_d = np.concatenate([self._d_w, self._d_w, self._d_c])
        self._rim_s = np.concatenate(
            [self._r_w - self._drop_w, self._r_w - self._drop_w, self._r_c - self._drop_c]
        )
        self._rim_owner = np.repeat([0, 1, 2], [nw, nw, self._d_c.shape[0]])
        self._drop_all = np.concatenate([self._drop_w, self._drop_w, self._drop_c])
        self._slices = (slice(0, nw), slice(nw, 2 * nw), slice(2 * nw, None))
        # Body underside sample points (body frame), at most ~5 cm apart.
        rear = p.body_length_m - p.body_front_m
        nx = max(2, math.ceil(p.body_length_m / 0.05) + 1)
        ny = max(2, math.ceil(p.body_width_m / 0.05) + 1)
        bx, by = np.meshgrid(
            np.linspace(-rear, p.body_front_m, nx),
            np.linspace(-0.5 * p.body_width_m, 0.5 * p.body_width_m, ny),
        )
        bx, by = bx.ravel(), by.ravel()
        lift = np.tan(p.overhang_chamfer_rad) * (
            np.maximum(bx - self._r_w, 0.0) + np.maximum(p.caster_x_m - self._r_c - bx, 0.0)
        )
        self._body_pts_t = np.stack([bx, by, -self._r_w + p.ground_clearance_m + lift])
        self._grade_x = np.linspace(-rear, p.body_front_m, 7)  # where the grade is measured
        self._grade_xc = self._grade_x - self._grade_x.mean()  # least-squares slope weights
        self._grade_xc /= float(np.dot(self._grade_xc, self._grade_xc))
        self._contact = _core._P3dxGeometry(
            self._centres_b,
            self._rim_d,
            self._rim_s,
            self._drop_all,
            nw,
            self._d_c.shape[0],
            self._grade_x,
            self._grade_xc,
            self._body_pts_t[0],
            self._body_pts_t[1],
            self._body_pts_t[2],
            p.max_step_m,
            p.track_width_m,
            p.caster_x_m,
            self._r_c - self._r_w,
        )

        # Sensor state.
        self._enc_scale = 1.0 + p.encoder_scale_std * self.rng.standard_normal(2)
        self._gyro_bias = p.gyro_bias_std_rad_s * self.rng.standard_normal(3)
        # Sensor state as Python floats: a few operations per substep, cheaper than on
        # NumPy arrays of 2 or 3 values and the same IEEE arithmetic.
        self._enc_scale_f = [float(v) for v in self._enc_scale]
        self._wheel_m = [0.0, 0.0]  # true distance rolled by (left, right) [m]
        self._wheel_meas_m = [0.0, 0.0]  # as the encoders count it [m]
        self._t = float(t0)
        self._next_gyro = math.floor(self._t * p.gyro_rate_hz) + 1
        self._gyro_acc = [0.0, 0.0, 0.0]  # ∫ body rate dt since the last gyro sample [rad]
        self._gyro_from = self._t  # time of the last gyro sample [s]
        self._next_enc = math.floor(self._t * p.encoder_rate_hz) + 1

        self._v = 0.0
        self._omega = 0.0
        self._rates = (0.0, 0.0, 0.0)  # body rates of the last substep [rad/s]
        self.collided = False
        self.stalled = False
        self.tipped = False
        self.event: Optional[str] = None
        self._x, self._y, self._yaw = x0, y0, wrap_2pi(float(start_yaw))
        state = self._settle_converged(
            self._x, self._y, self._yaw, 0.0, 0.0, 0.0, 0.0, iterations=40, tol=1e-10
        )
        if state["problem"] is not None:
            raise ValueError(f"start_xy: the robot does not fit at ({x0}, {y0}): {state['problem']}")
        self._z, self._roll, self._pitch = state["z"], state["roll"], state["pitch"]
        self.nav_frame = NavFrame.from_start(self.true_pose)

    @classmethod
    def from_scenario(
        cls, terrain: Terrain, scenario, params: Optional[P3dxParams] = None, seed=None
    ) -> "P3dxModel":
        """A robot at a scenario's start, with the scenario's ``[robot]`` overrides."""
        return cls(
            terrain,
            scenario.start.xy,
            scenario.start.yaw_rad,
            params if params is not None else scenario.robot_params(),
            seed=seed,
        )

    # -- state ---------------------------------------------------------------------------
    @property
    def t(self) -> float:
        """Simulated time [s]."""
        return self._t

    @property
    def true_pose(self) -> Pose:
        """World pose of the body origin (axle midpoint), REP-103, yaw in [0, 2π)."""
        return Pose(self._x, self._y, self._z, self._roll, self._pitch, self._yaw)

    @property
    def true_nav_pose(self) -> Pose:
        """The true pose in the navigation frame n (the body frame at the start)."""
        return self.nav_frame.to_nav(self.true_pose)

    @property
    def v(self) -> float:
        """Actual speed of the body origin along the surface [m/s]."""
        return self._v

    @property
    def omega(self) -> float:
        """Actual turn rate about the body z axis [rad/s]."""
        return self._omega

    @property
    def true_body_rates(self) -> np.ndarray:
        """True body angular rates over the last substep [rad/s] (no bias, no noise)."""
        return np.array(self._rates, dtype=float)

    @property
    def gyro_bias(self) -> np.ndarray:
        """The gyro's current bias [rad/s] (ground truth)."""
        return self._gyro_bias.copy()

    @property
    def encoder_ticks(self) -> Tuple[int, int]:
        """Current cumulative (left, right) encoder ticks."""
        ticks = np.floor(np.array(self._wheel_meas_m) * self.params.ticks_per_m)
        return int(ticks[0]), int(ticks[1])

    @property
    def halted(self) -> bool:
        """True once an event stops the robot for good (see ``halt_on_event``)."""
        return self.params.halt_on_event and (self.collided or self.stalled or self.tipped)

    # -- terrain contact ---------------------------------------------------------------
    # The contact model runs in C++ (include/ptinav/sim/p3dx_contact.hpp), on the geometry
    # built in __init__; these methods turn its results into the states used here.
    _WHEEL_NAMES = ("left wheel", "right wheel", "caster")

    def _state(self, result: tuple) -> dict:
        code, wheel, step_up, tx, ty, z, roll, pitch, grade = result
        problem = None
        if code == 1:
            problem = "a wheel left the terrain"
        elif code == 2:
            what = "step up" if step_up else "drop"
            problem = (
                f"collided: a {what} of more than {self.params.max_step_m} m under the "
                f"{self._WHEEL_NAMES[wheel]}"
            )
        elif code == 3:
            problem = "collided: the body left the terrain"
        elif code == 4:
            problem = f"collided: the body touches the terrain at ({tx:.2f}, {ty:.2f})"
        return {"problem": problem, "z": z, "roll": roll, "pitch": pitch, "grade": grade}

    def _settle(
        self,
        x: float,
        y: float,
        yaw: float,
        v_left: float,
        v_right: float,
        roll_guess: float,
        pitch_guess: float,
        check_body: bool = True,
    ) -> dict:
        """Pose of the robot standing at (x, y, yaw), and what is wrong with it, if anything.

        Each drive wheel and the caster is a disc in the body's x–z plane (placed with the
        attitude guess, the last one known). Its centre rests at the height where its
        lower rim first touches the terrain: z_c = max over the rim of [h(rim) − rim offset].
        A rolling disc whose supporting rim point lies higher than ``max_step_m`` above its
        lowest point meets a step it cannot climb (support ahead of the motion) or drops
        off one (support behind): both are collisions. For planar terrain the result is
        exact; roll and pitch then follow from the three centres of the rigid body. The
        grade is the least-squares slope of the terrain along the heading under the body.
        """
        return self._state(
            _core.sim_settle(
                self.terrain._native,
                self._contact,
                x,
                y,
                yaw,
                v_left,
                v_right,
                roll_guess,
                pitch_guess,
                check_body,
            )
        )

    def _check_body(self, state: dict, x: float, y: float, yaw: float) -> None:
        """The body underside of a settled state against the terrain (sets its problem)."""
        if state["problem"] is not None:
            return
        checked = self._state(
            _core.sim_check_body(
                self.terrain._native, self._contact, x, y, yaw, state["z"], state["roll"], state["pitch"]
            )
        )
        state["problem"] = checked["problem"]

    def _settle_converged(
        self, x, y, yaw, v_left, v_right, roll, pitch, iterations: int = 3, tol: float = 1e-3
    ) -> dict:
        """:meth:`_settle` repeated until the attitude used to place the rims agrees with
        the one found (each pass shrinks the difference about threefold); the body is then
        checked once, at the attitude found."""
        return self._state(
            _core.sim_settle_converged(
                self.terrain._native, self._contact, x, y, yaw, v_left, v_right, roll, pitch, iterations, tol
            )
        )

    # -- motion --------------------------------------------------------------------------
    def step(self, v_cmd: float, omega_cmd: float, dt: float, *, emergency: bool = False) -> StepResult:
        """Drive with commanded speed and turn rate for ``dt`` seconds.

        Parameters
        ----------
        v_cmd : float
            Commanded speed of the body origin along the surface [m/s] (forward positive).
        omega_cmd : float
            Commanded turn rate about the body z axis [rad/s] (counter-clockwise positive).
        dt : float
            Duration [s], in (0, 3600].
        emergency : bool
            An emergency stop is in force: the command is (0, 0) whatever is passed, and
            the robot brakes at ``estop_decel_m_s2`` instead of its acceleration limits.

        Returns
        -------
        StepResult
            The true state at the end and the sensor samples of the step.
        """
        if not (math.isfinite(v_cmd) and math.isfinite(omega_cmd)):
            raise ValueError("v_cmd, omega_cmd: must be finite")
        if not (math.isfinite(dt) and 0.0 < dt <= 3600.0):
            raise ValueError(f"dt: must be a number in (0, 3600] s, got {dt!r}")
        p = self.params
        v_cmd = max(-p.max_speed_m_s, min(p.max_speed_m_s, float(v_cmd)))
        omega_cmd = max(-p.max_turn_rate_rad_s, min(p.max_turn_rate_rad_s, float(omega_cmd)))
        if emergency:
            v_cmd = omega_cmd = 0.0
            rates = (p.estop_decel_m_s2, p.estop_decel_m_s2 / (0.5 * p.kinematic_track_m))
        else:
            rates = (p.accel_m_s2, p.turn_accel_rad_s2)
        n = max(1, math.ceil(dt / p.max_substep_s - 1e-9))
        h = dt / n
        g_t, g_w, e_t, e_l, e_r = [], [], [], [], []
        t_begin = self._t
        for i in range(n):
            # Each substep ends at an exact fraction of the step, so time does not drift.
            t_end = t_begin + dt if i == n - 1 else t_begin + (i + 1) * h
            self._substep(v_cmd, omega_cmd, rates, t_end - self._t, t_end, g_t, g_w, e_t, e_l, e_r)
        gyro = GyroSamples(np.array(g_t, dtype=float), np.array(g_w, dtype=float).reshape(-1, 3))
        enc = EncoderSamples(
            np.array(e_t, dtype=float), np.array(e_l, dtype=np.int64), np.array(e_r, dtype=np.int64)
        )
        return StepResult(
            self._t, self.true_pose, self._v, self._omega, gyro, enc, self.collided, self.stalled, self.tipped
        )

    def _flag(self, kind: str, message: str) -> None:
        setattr(self, kind, True)
        if self.event is None:
            self.event = f"t = {self._t:.3f} s: {message}"

    def _substep(self, v_cmd, omega_cmd, rates, h, t_end, g_t, g_w, e_t, e_l, e_r) -> None:
        p = self.params
        t_start = self._t
        att_old = (self._roll, self._pitch, self._yaw)
        moved = False
        dist_l = dist_r = 0.0
        if not self.halted:
            v = _approach(self._v, v_cmd, rates[0] * h)
            w = _approach(self._omega, omega_cmd, rates[1] * h)
            # Planar motion of the axle midpoint: v along the tilted body x axis, whose
            # horizontal part is cos θ; yaw rate from the body z rate, ψ̇ ≈ r cos φ / cos θ.
            yaw_rate = w * math.cos(self._roll) / math.cos(self._pitch)
            yaw_mid = self._yaw + 0.5 * yaw_rate * h
            step = v * math.cos(self._pitch) * h
            x = self._x + step * math.cos(yaw_mid)
            y = self._y + step * math.sin(yaw_mid)
            yaw = wrap_2pi(self._yaw + yaw_rate * h)
            v_l, v_r = geometry.wheel_speeds(v, w, p.kinematic_track_m)
            state = self._settle_converged(x, y, yaw, v_l, v_r, self._roll, self._pitch)
            grade = state["grade"]
            if state["problem"] is not None:
                self._flag("collided", state["problem"])
            elif v > 0.0 and grade > p.max_grade_rad or v < 0.0 and grade < -p.max_grade_rad:
                self._flag("stalled", f"stalled on a grade of {math.degrees(abs(grade)):.1f}°")
            elif abs(state["roll"]) > p.tip_angle_rad or abs(state["pitch"]) > p.tip_angle_rad:
                self._flag(
                    "tipped",
                    f"tipped over (roll {math.degrees(state['roll']):.1f}°, "
                    f"pitch {math.degrees(state['pitch']):.1f}°)",
                )
            else:
                moved = True
                self._x, self._y, self._yaw = x, y, yaw
                self._z, self._roll, self._pitch = state["z"], state["roll"], state["pitch"]
                self._v, self._omega = v, w
                dist_l, dist_r = v_l * h, v_r * h
        if not moved:
            self._v = self._omega = 0.0
        self._t = t_end
        # log(R_oldᵀ R_new) / h, the mean body rate over the substep (ptinav.frames.rotation_log).
        rates3 = _core.sim_body_rates(*att_old, self._roll, self._pitch, self._yaw, h)
        self._rates = rates3
        rx, ry, rz = rates3

        # Encoders: the rolled distance, scaled and with random slip (σ ∝ √distance).
        wm, wmm, scale = self._wheel_m, self._wheel_meas_m, self._enc_scale_f
        mb_l, mb_r = wmm
        wm[0] += dist_l
        wm[1] += dist_r
        z = self.rng.standard_normal(2)
        k = p.slip_noise_m_sqrt_m
        wmm[0] = mb_l + (dist_l * scale[0] + k * math.sqrt(abs(dist_l)) * float(z[0]))
        wmm[1] = mb_r + (dist_r * scale[1] + k * math.sqrt(abs(dist_r)) * float(z[1]))
        tpm = p.ticks_per_m
        while self._next_enc / p.encoder_rate_hz <= self._t + 1e-9:
            te = self._next_enc / p.encoder_rate_hz
            u = (te - t_start) / h
            e_t.append(te)
            e_l.append(int(math.floor((mb_l + u * (wmm[0] - mb_l)) * tpm)))
            e_r.append(int(math.floor((mb_r + u * (wmm[1] - mb_r)) * tpm)))
            self._next_enc += 1

        # Gyro: an integrating rate sensor. Each sample is the mean body rate over its own
        # sample period (the rotation of the substeps it spans, divided by the period), plus
        # bias and white noise (σ = density·√rate). The substep's rate read at the sample
        # instant instead would weigh each substep by the number of sample instants it
        # happens to hold (1 or 2 for 13.3 ms substeps and 10 ms samples), and on rough
        # ground, where the rate changes every substep, the integrated attitude would
        # random-walk by tenths of a degree within seconds.
        sigma = p.gyro_noise_density * math.sqrt(p.gyro_rate_hz)
        t_prev = t_start
        acc = self._gyro_acc
        bx, by, bz = self._gyro_bias.tolist()
        while self._next_gyro / p.gyro_rate_hz <= self._t + 1e-9:
            ts = self._next_gyro / p.gyro_rate_hz
            dt_acc = max(0.0, ts - t_prev)
            period = max(ts - self._gyro_from, 1e-12)
            noise = self.rng.standard_normal(3)
            g_t.append(0.5 * (self._gyro_from + ts))  # the mean belongs to the middle of its period
            g_w.append(
                (
                    (acc[0] + rx * dt_acc) / period + bx + sigma * float(noise[0]),
                    (acc[1] + ry * dt_acc) / period + by + sigma * float(noise[1]),
                    (acc[2] + rz * dt_acc) / period + bz + sigma * float(noise[2]),
                )
            )
            acc = [0.0, 0.0, 0.0]
            self._gyro_from = t_prev = ts
            self._next_gyro += 1
        dt_acc = max(0.0, self._t - t_prev)
        self._gyro_acc = [acc[0] + rx * dt_acc, acc[1] + ry * dt_acc, acc[2] + rz * dt_acc]
        if p.gyro_bias_walk > 0.0:
            self._gyro_bias = self._gyro_bias + p.gyro_bias_walk * math.sqrt(h) * self.rng.standard_normal(3)
