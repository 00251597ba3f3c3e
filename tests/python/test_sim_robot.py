"""The P3-DX model: kinematics and limits, attitude on ramps (REP-103 signs), curbs that
collide, steps it climbs, grades that stall, tipping, encoders, the gyro, and the
navigation frame."""

import math

import numpy as np
import pytest

from ptinav.core import Pose
from ptinav.frames import euler_from_rotation, rotation_from_euler, rotation_log
from ptinav.sim import Box, Goal, Limits, P3dxModel, P3dxParams, Ramp, Scenario, Start, Terrain, World

R_WHEEL = 0.0975
QUIET = dict(slip_noise_m_sqrt_m=0.0, gyro_noise_density=0.0, gyro_bias_std_rad_s=0.0)


def terrain(*features, size=(12.0, 6.0), res=0.02, roughness=0.0):
    scn = Scenario(
        name="t",
        world=World(size=size, resolution=res, roughness=roughness),
        start=Start((1.0, 1.0)),
        goal=Goal((2.0, 2.0)),
        limits=Limits(10.0),
        features=tuple(features),
    )
    return Terrain.from_scenario(scn)


def drive(robot, v, omega, seconds, dt=0.02):
    out = None
    for _ in range(int(round(seconds / dt))):
        out = robot.step(v, omega, dt)
    return out


def test_straight_drive_at_constant_speed_covers_v_times_t():
    robot = P3dxModel(Terrain.flat((12.0, 6.0)), (1.0, 3.0), 0.0, P3dxParams(**QUIET))
    drive(robot, 0.4, 0.0, 2.0)  # 0.4 m/s reached after 1.33 s
    assert robot.v == pytest.approx(0.4)
    x0 = robot.true_pose.x
    drive(robot, 0.4, 0.0, 5.0)
    p = robot.true_pose
    assert p.x - x0 == pytest.approx(2.0, abs=1e-9)
    assert p.y == pytest.approx(3.0, abs=1e-12)
    assert p.z == pytest.approx(R_WHEEL, abs=1e-9)
    assert p.roll == pytest.approx(0.0, abs=1e-9) and p.pitch == pytest.approx(0.0, abs=1e-9)
    assert robot.t == pytest.approx(7.0)


def test_speed_turn_rate_and_acceleration_are_limited():
    p = P3dxParams(**QUIET)
    robot = P3dxModel(Terrain.flat((12.0, 6.0)), (6.0, 3.0), 0.0, p)
    robot.step(5.0, 0.0, 0.5)
    assert robot.v == pytest.approx(p.accel_m_s2 * 0.5)
    drive(robot, 5.0, 0.0, 6.0)
    assert robot.v == pytest.approx(p.max_speed_m_s) or robot.collided  # may reach the wall
    spin = P3dxModel(Terrain.flat((12.0, 6.0)), (6.0, 3.0), 0.0, p)
    drive(spin, 0.0, 100.0, 8.0)
    assert spin.omega == pytest.approx(p.max_turn_rate_rad_s)


def test_an_emergency_stop_brakes_at_its_own_deceleration_and_overrides_the_command():
    p = P3dxParams(**QUIET)
    normal = P3dxModel(Terrain.flat((12.0, 6.0)), (1.0, 3.0), 0.0, p)
    hard = P3dxModel(Terrain.flat((12.0, 6.0)), (1.0, 3.0), 0.0, p)
    for robot in (normal, hard):
        drive(robot, 0.4, 0.5, 2.0)
        assert robot.v == pytest.approx(0.4) and robot.omega == pytest.approx(0.5)
    p0 = hard.true_pose
    hard.step(0.4, 0.5, 0.1, emergency=True)  # the command is ignored: it brakes
    assert hard.v == pytest.approx(0.4 - p.estop_decel_m_s2 * 0.1)
    half = 0.5 * p.track_width_m
    assert hard.omega == pytest.approx(max(0.0, 0.5 - p.estop_decel_m_s2 / half * 0.1))
    hard.step(0.0, 0.0, 0.2, emergency=True)
    assert hard.v == 0.0 and hard.omega == 0.0  # at rest 0.2 s after the stop
    # stopping distance v²/2a, within one substep's travel
    p1 = hard.true_pose
    travel = math.hypot(p1.x - p0.x, p1.y - p0.y)
    assert travel == pytest.approx(0.4**2 / (2 * p.estop_decel_m_s2), abs=0.4 * p.max_substep_s)
    normal.step(0.0, 0.0, 0.3)
    assert normal.v == pytest.approx(0.4 - p.accel_m_s2 * 0.3)  # a plain stop is gentler


def test_turning_in_place_turns_by_omega_times_t_and_stays_put():
    robot = P3dxModel(Terrain.flat((12.0, 6.0)), (6.0, 3.0), 0.0, P3dxParams(**QUIET))
    drive(robot, 0.0, 0.5, 1.0)  # ramp-up: 100°/s² reaches 0.5 rad/s in 0.29 s
    yaw0 = robot.true_pose.yaw
    drive(robot, 0.0, 0.5, 2.0)
    p = robot.true_pose
    assert (p.yaw - yaw0) % (2 * math.pi) == pytest.approx(1.0, abs=1e-9)
    assert (p.x, p.y) == pytest.approx((6.0, 3.0), abs=1e-12)


def test_climbing_a_ramp_pitches_the_nose_up_negative_and_lifts_the_axle():
    slope = math.radians(10.0)
    rise = 4.0 * math.tan(slope)
    t = terrain(
        Ramp(center=(6.0, 3.0), size=(4.0, 4.0), rise=rise, base=0.0),
        Box(center=(10.0, 3.0), size=(4.0, 6.0), height=rise),
    )
    robot = P3dxModel(t, (2.0, 3.0), 0.0, P3dxParams(**QUIET))
    drive(robot, 0.4, 0.0, 10.0)  # well onto the ramp (x ≈ 5.7)
    p = robot.true_pose
    assert 4.6 < p.x < 7.5
    assert not (robot.collided or robot.stalled or robot.tipped)
    assert p.pitch == pytest.approx(-slope, abs=math.radians(0.1))  # REP-103: nose up < 0
    assert p.roll == pytest.approx(0.0, abs=1e-6)
    # The axle sits a wheel radius above the slope, along its normal.
    assert p.z - t.height(p.x, p.y) == pytest.approx(R_WHEEL / math.cos(slope), abs=1e-3)
    # Facing downhill on the same ramp the nose points down: pitch > 0.
    down = P3dxModel(t, (6.0, 3.0), math.pi, P3dxParams(**QUIET))
    assert down.true_pose.pitch == pytest.approx(slope, abs=math.radians(0.1))


def test_attitude_on_a_side_slope_matches_the_plane_roll_and_pitch_of_spec_6():
    slope = math.radians(12.0)
    t = terrain(
        Ramp(center=(6.0, 3.0), size=(6.0, 10.0), rise=6.0 * math.tan(slope), yaw_deg=90.0), size=(12.0, 10.0)
    )
    n = np.array([0.0, -math.sin(slope), math.cos(slope)])  # the ramp rises along +y
    for yaw in (0.0, 0.7, 2.0, 4.0):
        robot = P3dxModel(t, (6.0, 3.0), yaw, P3dxParams(**QUIET))
        f = np.array([math.cos(yaw), math.sin(yaw), 0.0])
        left = np.array([-math.sin(yaw), math.cos(yaw), 0.0])
        roll, pitch = math.asin(-n @ left), math.atan2(n @ f, n[2])
        assert robot.true_pose.roll == pytest.approx(roll, abs=math.radians(0.1))
        assert robot.true_pose.pitch == pytest.approx(pitch, abs=math.radians(0.1))


def test_a_12cm_curb_is_a_collision_that_stops_the_robot():
    t = terrain(Box(center=(9.0, 3.0), size=(6.0, 6.0), height=0.12))  # curb face at x = 6
    robot = P3dxModel(t, (2.0, 3.0), 0.0, P3dxParams(**QUIET))
    drive(robot, 0.5, 0.0, 20.0)
    assert robot.collided and not robot.stalled and not robot.tipped
    assert "collided" in robot.event
    p = robot.true_pose
    assert p.x + robot.params.body_front_m < 6.0 + 0.01  # stopped at the curb, not on it
    assert robot.v == 0.0
    out = robot.step(0.5, 0.0, 1.0)  # halted for good
    assert out.pose.x == p.x and out.collided
    assert out.gyro.t.size == 100  # the sensors keep running


def test_a_2cm_step_is_climbed_and_a_3cm_step_stops_a_wheel():
    for step, climbs in ((0.02, True), (0.03, False)):
        t = terrain(Box(center=(9.0, 3.0), size=(6.0, 6.0), height=step))
        robot = P3dxModel(t, (4.0, 3.0), 0.0, P3dxParams(**QUIET))
        drive(robot, 0.3, 0.0, 10.0)
        if climbs:
            assert not robot.collided
            assert robot.true_pose.x > 6.5
            assert robot.true_pose.z == pytest.approx(R_WHEEL + step, abs=1e-6)
        else:
            assert robot.collided
            assert "wheel" in robot.event  # the wheel rule, not the body (clearance 6 cm)
            assert robot.true_pose.x < 6.0


def test_a_20_degree_ramp_stalls_the_robot():
    slope = math.radians(20.0)
    t = terrain(Ramp(center=(7.0, 3.0), size=(4.0, 4.0), rise=4.0 * math.tan(slope)))
    robot = P3dxModel(t, (3.0, 3.0), 0.0, P3dxParams(**QUIET))
    drive(robot, 0.3, 0.0, 20.0)
    assert robot.stalled and not robot.collided
    assert "grade" in robot.event
    # It stops where the grade under its body reaches 14°: partly on the ramp.
    assert 5.0 < robot.true_pose.x < 5.6
    # A 12° ramp is climbed.
    ok = P3dxModel(
        terrain(Ramp(center=(7.0, 3.0), size=(4.0, 4.0), rise=4.0 * math.tan(math.radians(12.0)))),
        (3.0, 3.0),
        0.0,
        P3dxParams(**QUIET),
    )
    drive(ok, 0.3, 0.0, 20.0)
    assert not ok.stalled and ok.true_pose.x > 7.0


def test_driving_across_a_30_degree_side_slope_tips_the_robot():
    slope = math.radians(30.0)
    t = terrain(
        Ramp(center=(6.0, 3.0), size=(6.0, 12.0), rise=6.0 * math.tan(slope), yaw_deg=90.0), size=(12.0, 10.0)
    )
    robot = P3dxModel(t, (3.0, 3.0), 0.0, P3dxParams(**QUIET))  # along the contour
    assert abs(robot.true_pose.roll) == pytest.approx(slope, abs=math.radians(0.2))
    robot.step(0.2, 0.0, 0.1)
    assert robot.tipped and "tipped" in robot.event


def test_encoders_count_ticks_per_metre_of_each_wheel():
    p = P3dxParams(**QUIET)
    assert p.ticks_per_m == pytest.approx(500 * 4 * 38.3 / (math.pi * 0.195))
    robot = P3dxModel(Terrain.flat((12.0, 6.0)), (1.0, 3.0), 0.0, p)
    out = drive(robot, 0.4, 0.0, 6.0)
    s = robot.true_pose.x - 1.0
    left, right = robot.encoder_ticks
    assert left == right == math.floor(s * p.ticks_per_m)
    assert out.encoders.t[-1] == pytest.approx(6.0)
    # 10 Hz samples, increasing while moving forward.
    assert np.allclose(np.diff(out.encoders.t), 0.1) or out.encoders.t.size == 1
    spin = P3dxModel(Terrain.flat((12.0, 6.0)), (6.0, 3.0), 0.0, p)
    drive(spin, 0.0, 1.0, 3.0)
    left, right = spin.encoder_ticks
    assert left < 0 < right and left == pytest.approx(-right, abs=1)


def test_encoder_slip_noise_grows_as_the_square_root_of_the_distance():
    k = 0.01
    p = P3dxParams(slip_noise_m_sqrt_m=k, accel_m_s2=100.0, gyro_noise_density=0.0)
    errors = []
    for seed in range(150):
        robot = P3dxModel(Terrain.flat((6.0, 4.0)), (1.0, 2.0), 0.0, p, seed=seed)
        robot.step(1.0, 0.0, 1.0)
        d = robot.true_pose.x - 1.0
        errors.append(robot.encoder_ticks[0] / p.ticks_per_m - d)
    e = np.array(errors)
    assert abs(e.mean()) < 4 * k / math.sqrt(e.size)
    assert e.std() == pytest.approx(k * math.sqrt(1.0), rel=0.2)


def test_gyro_at_rest_reads_its_bias_plus_white_noise_at_100_hz():
    p = P3dxParams(gyro_bias_std_rad_s=math.radians(20.0) / 3600.0)
    robot = P3dxModel(Terrain.flat((6.0, 4.0)), (3.0, 2.0), 0.0, p, seed=5)
    out = robot.step(0.0, 0.0, 30.0)
    g = out.gyro
    assert g.t.size == 3000 and np.allclose(np.diff(g.t), 0.01)
    sigma = p.gyro_noise_density * math.sqrt(p.gyro_rate_hz)
    assert np.all(np.abs(g.rates.mean(axis=0) - robot.gyro_bias) < 4 * sigma / math.sqrt(3000))
    assert g.rates.std(axis=0) == pytest.approx([sigma] * 3, rel=0.1)


def test_gyro_rates_are_body_frame_and_integrate_to_the_true_attitude():
    # Noise-free gyro, 10 ms substeps = the gyro period: composing R ← R·exp([ω]·dt) from
    # the samples must give back the true attitude after a drive over a ramp while turning.
    t = terrain(Ramp(center=(6.0, 3.0), size=(3.0, 6.0), rise=0.4), size=(12.0, 6.0))
    robot = P3dxModel(t, (3.8, 2.5), 0.0, P3dxParams(**QUIET))
    r = rotation_from_euler(robot.true_pose.roll, robot.true_pose.pitch, robot.true_pose.yaw)
    turned = 0.0
    for _ in range(600):
        out = robot.step(0.3, 0.1, 0.01)
        for w in out.gyro.rates:
            a = np.linalg.norm(w) * 0.01
            k = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]]) * 0.01
            r = r @ (
                np.eye(3)
                + (math.sin(a) / a if a else 1.0) * k
                + ((1 - math.cos(a)) / a**2 if a else 0.5) * k @ k
            )
            turned += w[2] * 0.01
    p = robot.true_pose
    assert not robot.collided and abs(p.pitch) > 0.01  # it did get onto the ramp
    roll, pitch, yaw = euler_from_rotation(r)
    assert (roll, pitch) == pytest.approx((p.roll, p.pitch), abs=1e-6)
    assert math.remainder(yaw - p.yaw, 2 * math.pi) == pytest.approx(0.0, abs=1e-6)
    assert turned > 0.4  # left turn: +z rate (REP-103)


def test_gyro_samples_are_period_means_so_the_attitude_does_not_walk_on_rough_ground():
    # Regression: with the default 13.3 ms substeps and 10 ms gyro samples, reading the
    # substep's rate at each sample instant weighs substeps by 1 or 2 samples; on rough
    # ground, where the rate changes every substep, the navigator's attitude then walked by
    # up to 0.5° within seconds. Samples that are means over their own period (stamped at
    # its middle) integrate, through the navigator's own estimator, to the true attitude.
    from ptinav.core import PoseEstimator
    from ptinav.sim import Bumps

    t = terrain(
        Bumps(center=(6.0, 3.0), size=(10.0, 5.0), amplitude=0.03, wavelength=0.8),
        size=(12.0, 6.0),
        roughness=0.003,
    )
    robot = P3dxModel(t, (2.0, 3.0), 0.0, P3dxParams(**QUIET))
    est = PoseEstimator(pose=Pose(0.0, 0.0, 0.0, robot.true_pose.roll, robot.true_pose.pitch, 0.0), t=robot.t)
    yaw0 = robot.true_pose.yaw
    worst = 0.0
    for i in range(1500):  # 20 s of LMS periods, weaving over the bumps
        out = robot.step(0.3, 0.5 if (i // 75) % 2 else -0.5, 1.0 / 75.0)
        est.add_gyro_samples(out.gyro.t, out.gyro.rates)
        est.add_encoder_samples(out.encoders.t, np.zeros(out.encoders.t.size), np.zeros(out.encoders.t.size))
    for _ in range(60):  # stop: the rates fall to 0, no sample lag
        out = robot.step(0.0, 0.0, 1.0 / 75.0)
        est.add_gyro_samples(out.gyro.t, out.gyro.rates)
        est.add_encoder_samples(out.encoders.t, np.zeros(out.encoders.t.size), np.zeros(out.encoders.t.size))
    assert not robot.collided and robot.true_body_rates is not None
    p, e = robot.true_pose, est.pose_at(out.gyro.t[-1])
    worst = max(
        abs(e.roll - p.roll), abs(e.pitch - p.pitch), abs(math.remainder(e.yaw + yaw0 - p.yaw, 2 * math.pi))
    )
    assert worst < math.radians(0.05)


def test_robot_starts_in_the_nav_frame_origin():
    robot = P3dxModel(Terrain.flat((6.0, 4.0)), (3.0, 2.0), 2.0)
    p = robot.true_nav_pose
    assert (p.x, p.y, p.z) == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)


def test_bad_arguments_are_value_errors_naming_them():
    flat = Terrain.flat((6.0, 4.0))
    with pytest.raises(ValueError, match="start_xy"):
        P3dxModel(flat, (10.0, 2.0), 0.0)
    with pytest.raises(ValueError, match="start_xy"):  # a box under the body
        P3dxModel(terrain(Box(center=(3.1, 3.0), size=(0.2, 0.2), height=0.3)), (3.0, 3.0), 0.0)
    robot = P3dxModel(flat, (3.0, 2.0), 0.0)
    with pytest.raises(ValueError, match="dt"):
        robot.step(0.1, 0.0, 0.0)
    with pytest.raises(ValueError, match="v_cmd"):
        robot.step(math.nan, 0.0, 0.1)
    with pytest.raises(ValueError, match="max_step_m"):
        P3dxParams(max_step_m=-0.01)
    with pytest.raises(ValueError, match="caster_x_m"):
        P3dxParams(caster_x_m=0.1)


# --- the C++ contact model against the NumPy formulation it replaced -------------------


def _reference_settle(robot, x, y, yaw, v_left, v_right, roll_guess, pitch_guess, check_body=True):
    """The contact model as NumPy code (docs/simulator.md, "P3-DX model"): the C++ one must
    give the same floats, bit for bit."""
    p = robot.params
    rot = rotation_from_euler(roll_guess, pitch_guess, yaw)
    bx, bz = rot[:, 0], rot[:, 2]
    centres = robot._centres_b @ rot.T
    own = robot._rim_owner
    d, s = robot._rim_d, robot._rim_s
    c, sn = math.cos(yaw), math.sin(yaw)
    gx = robot._grade_x
    px = np.concatenate([x + centres[own, 0] + d * bx[0] - s * bz[0], x + c * gx])
    py = np.concatenate([y + centres[own, 1] + d * bx[1] - s * bz[1], y + sn * gx])
    heights = robot.terrain.heights_at(px, py)
    n_rim = own.shape[0]
    lift = heights[:n_rim] - (d * bx[2] - s * bz[2])
    if np.isnan(heights).any():
        return {"problem": "a wheel left the terrain", "z": 0.0, "roll": 0.0, "pitch": 0.0, "grade": 0.0}
    grade = math.atan(float(np.dot(robot._grade_xc, heights[n_rim:])))
    centre_z, problem = [], None
    for j, (vel, name) in enumerate(
        zip((v_left, v_right, 0.5 * (v_left + v_right)), ("left wheel", "right wheel", "caster"))
    ):
        sl = robot._slices[j]
        seg = lift[sl]
        k = int(seg.argmax())
        centre_z.append(float(seg[k]))
        if problem is None and float(robot._drop_all[sl][k]) > p.max_step_m and vel != 0.0:
            what = "step up" if d[sl][k] * vel > 0.0 else "drop"
            problem = f"collided: a {what} of more than {p.max_step_m} m under the {name}"
    z_l, z_r, z_c = centre_z
    z = 0.5 * (z_l + z_r)
    roll = pitch = 0.0
    a, b0 = p.caster_x_m, robot._r_c - robot._r_w
    for _ in range(4):
        roll = math.asin(max(-1.0, min(1.0, (z_l - z_r) / (p.track_width_m * math.cos(pitch)))))
        b = b0 * math.cos(roll)
        g = -a * math.sin(pitch) + b * math.cos(pitch) - (z_c - z)
        dg = -a * math.cos(pitch) - b * math.sin(pitch)
        pitch -= g / dg
    state = {"problem": problem, "z": z, "roll": roll, "pitch": pitch, "grade": grade}
    if check_body and problem is None:
        rot = rotation_from_euler(roll, pitch, yaw)
        body = rot @ robot._body_pts_t
        body[0] += x
        body[1] += y
        body[2] += z
        hb = robot.terrain.heights_at(body[0], body[1])
        if np.isnan(hb).any():
            state["problem"] = "collided: the body left the terrain"
        elif (hb > body[2]).any():
            k = int(np.argmax(hb - body[2]))
            state["problem"] = (
                f"collided: the body touches the terrain at ({body[0, k]:.2f}, {body[1, k]:.2f})"
            )
    return state


def _fma_blas() -> bool:
    """Whether NumPy's BLAS accumulates small products with fused multiply-adds (the
    C++ model reproduces that rounding; without it the two differ in the last bit)."""
    rng = np.random.default_rng(5)
    a, b = rng.standard_normal((50, 3)), rng.standard_normal((3, 50))
    plain = (a[:, :1] * b[:1, :] + a[:, 1:2] * b[1:2, :]) + a[:, 2:] * b[2:, :]
    return not np.array_equal(a @ b, plain)


def test_the_contact_model_matches_its_numpy_formulation():
    ground = terrain(
        Ramp(center=(4.0, 3.0), size=(2.0, 3.0), rise=0.2),
        Box(center=(7.0, 3.0), size=(1.0, 6.0), height=0.04),
        Box(center=(9.0, 2.0), size=(0.4, 0.4), height=0.3, yaw_deg=30.0),
        roughness=0.004,
    )
    robot = P3dxModel(ground, (1.0, 3.0), 0.0, P3dxParams(**QUIET))
    rng = np.random.default_rng(11)
    exact = _fma_blas()
    seen = set()
    for _ in range(3000):
        x, y = rng.uniform(-0.2, 12.2), rng.uniform(-0.2, 6.2)
        yaw = rng.uniform(0.0, 2.0 * math.pi)
        vl, vr = rng.choice([-0.3, 0.0, 0.4]), rng.choice([-0.3, 0.0, 0.4])
        roll, pitch = rng.normal(0.0, 0.05, 2)
        for check in (False, True):
            want = _reference_settle(robot, x, y, yaw, vl, vr, roll, pitch, check)
            got = robot._settle(x, y, yaw, vl, vr, roll, pitch, check)
            assert got["problem"] == want["problem"]
            seen.add((want["problem"] or "none").split(" at ")[0])
            for key in ("z", "roll", "pitch", "grade"):
                if exact:
                    assert got[key] == want[key], key
                else:
                    assert got[key] == pytest.approx(want[key], rel=1e-12, abs=1e-12), key
    # The sample covers free poses and every kind of problem.
    assert {
        "none",
        "a wheel left the terrain",
        "collided: the body left the terrain",
        "collided: the body touches the terrain",
    } <= seen
    assert any("step up" in k for k in seen) and any("drop" in k for k in seen)


def test_body_rates_match_the_rotation_log():
    from ptinav import _core

    rng = np.random.default_rng(3)
    exact = _fma_blas()
    for _ in range(2000):
        a = rng.normal(0.0, 0.3, 3) + np.array([0.0, 0.0, rng.uniform(0, 2 * math.pi)])
        b = a + rng.normal(0.0, 10.0 ** rng.uniform(-12, -1), 3)
        h = 1.0 / 75.0
        want = rotation_log(rotation_from_euler(*a).T @ rotation_from_euler(*b)) / h
        got = np.array(_core.sim_body_rates(*a, *b, h))
        if exact:
            assert np.array_equal(got, want)
        else:
            np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12)
