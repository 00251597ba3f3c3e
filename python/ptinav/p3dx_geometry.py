"""The Pioneer P3-DX's drive geometry, defined once for the simulator, the driver and the
emulator (docs/simulator.md, "P3-DX model"; docs/devices.md, "P3-DX conversions").

Two tracks describe the robot, and each has one use:

- :data:`TRACK_WIDTH_M` (0.33 m) is where the wheels stand: the distance between the drive
  wheels' mid-planes (381 mm overall width less a tyre of about 48 mm). The simulator
  places the wheels on the terrain with it (roll from the two wheel heights).
- :data:`KINEMATIC_TRACK_M` (2 / DiffConvFactor = 357 mm) is how far the wheels roll
  apart per radian of turn: the wheel-speed difference per turn rate. ARIA's P3-DX
  parameters (``p3dx-sh.p``) give DiffConvFactor 0.0056 rad/s per mm/s of half the
  wheel-speed difference, ω = (v_r − v_l) / 2 · DiffConvFactor; tyre scrub makes it
  exceed the geometric track. The wheel speeds of a SIP, the encoders and the simulated
  wheel travel all follow it, so that the heading, ROTVEL and the wheel speeds agree in
  the units ARCOS defines (P3OM ch. 6, standard SIP) for a client that converts with the
  P3-DX's DiffConvFactor.
"""

from __future__ import annotations

import math
from typing import Tuple

WHEEL_DIAMETER_M = 0.195  #: drive wheels [m] (Pioneer 3-DX datasheet)
TRACK_WIDTH_M = 0.33  #: between the drive wheels' mid-planes [m]
#: rad/s of turn per mm/s of half the wheel-speed difference (ARIA ``p3dx-sh.p``)
DIFF_CONV_FACTOR = 0.0056
#: wheel-speed difference per turn rate [m/rad]: 2 / DiffConvFactor = 0.357 m
KINEMATIC_TRACK_M = 2.0 / (DIFF_CONV_FACTOR * 1000.0)

# Accelerations of the drive: the ARCOS defaults TransAccel 300 mm/s², RotAccel 100°/s²
# (P3OM ch. 6), which the simulator drives with and the emulator reports in CONFIGpac.
TRANS_ACCEL_MPS2 = 0.3
ROT_ACCEL_RADPS2 = math.radians(100.0)


def diff_conv_factor(kinematic_track_m: float = KINEMATIC_TRACK_M) -> float:
    """DiffConvFactor [rad/s per mm/s] of a robot with this kinematic track [m]."""
    return 2.0 / (kinematic_track_m * 1000.0)


def wheel_speeds(
    v_mps: float, omega_radps: float, kinematic_track_m: float = KINEMATIC_TRACK_M
) -> Tuple[float, float]:
    """(left, right) wheel speeds [m/s] of a body moving at v [m/s] and turning at ω
    [rad/s]: v ∓ ω · track / 2."""
    half = 0.5 * kinematic_track_m
    return v_mps - omega_radps * half, v_mps + omega_radps * half


def body_velocity(
    v_left_mps: float, v_right_mps: float, kinematic_track_m: float = KINEMATIC_TRACK_M
) -> Tuple[float, float]:
    """(v [m/s], ω [rad/s]) of wheel speeds [m/s]: the inverse of :func:`wheel_speeds`."""
    return 0.5 * (v_left_mps + v_right_mps), (v_right_mps - v_left_mps) / kinematic_track_m
