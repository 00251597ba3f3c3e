"""The LMS 200 beam model: analytic ranges on flat ground (through the core's Eq. 11),
a curb face, a mixed pixel at a depth edge, the 8.183 m limit and its code, noise
statistics, the 8-bit reflectivity and the skewed scan of a moving robot."""

import math

import numpy as np
import pytest

from ptinav.core import MountParams, Pose, scan_to_points
from ptinav.sim import (
    LMS_NO_ECHO_MM,
    Box,
    Goal,
    Limits,
    Lms200Model,
    Lms200Params,
    Scenario,
    Start,
    Terrain,
    World,
    lms_bearings,
)

MOUNT = MountParams()
EXACT = Lms200Params(range_noise_std_m=0.0, footprint_rays=1, quantize_mm=False)
AXLE = 0.0975  # body origin above the ground [m]


def receiver_height(mount=MOUNT, ground=0.0):
    """Receiver above the ground for a level robot: g+h + p·cos α − b·sin α + axle height."""
    a = mount.tilt_rad
    return (
        AXLE
        + mount.bracket_z_m
        + mount.receiver_z_m * math.cos(a)
        - mount.receiver_x_m * math.sin(a)
        - ground
    )


def scene(*features, size=(20.0, 12.0), res=0.02, **world):
    scn = Scenario(
        name="t",
        world=World(size=size, resolution=res, **world),
        start=Start((1.0, 1.0)),
        goal=Goal((2.0, 2.0)),
        limits=Limits(10.0),
        features=tuple(features),
    )
    return Terrain.from_scenario(scn)


def test_bearings_run_from_minus_90_to_plus_90_degrees_rightmost_first():
    b = lms_bearings()
    assert b.shape == (181,)
    assert b[0] == pytest.approx(-math.pi / 2) and b[90] == 0.0 and b[180] == pytest.approx(math.pi / 2)


def test_flat_ground_returns_land_on_the_ground_through_eq_11():
    t = Terrain.flat((20.0, 20.0))
    lidar = Lms200Model(t, params=EXACT, seed=0)
    pose = Pose(10.0, 10.0, AXLE, math.radians(3.0), math.radians(-4.0), 0.7)
    scan = lidar.scan(pose)
    pts = scan_to_points(scan.ranges[scan.valid], scan.bearings[scan.valid], pose, MOUNT)
    assert np.allclose(pts[:, 2], 0.0, atol=1e-6)
    # Level robot: the central beam descends at the tilt α from the receiver.
    level = lidar.scan(Pose(10.0, 10.0, AXLE, 0.0, 0.0, 0.0))
    assert level.ranges[90] == pytest.approx(receiver_height() / math.sin(MOUNT.tilt_rad), abs=1e-6)


def test_beams_that_would_reach_the_ground_beyond_8183mm_report_no_echo():
    t = Terrain.flat((24.0, 24.0))
    scan = Lms200Model(t, params=EXACT, seed=0).scan(Pose(12.0, 12.0, AXLE, 0.0, 0.0, 0.0))
    # Beam β descends at sin α·cos β per metre: it meets the ground at h / (sin α·cos β).
    h, sa = receiver_height(), math.sin(MOUNT.tilt_rad)
    reach = h / (sa * np.cos(scan.bearings))
    want = reach < 8.183
    far = np.abs(reach - 8.183) > 0.01  # leave out the beams that graze the limit
    assert np.array_equal(scan.valid[far], want[far])
    assert np.all(scan.range_mm[~scan.valid] == LMS_NO_ECHO_MM)
    assert np.all(scan.ranges[~scan.valid] == pytest.approx(8.191))
    assert np.all(scan.reflectivity[~scan.valid] == 0)
    assert np.all(scan.range_mm[scan.valid] < 8183)
    assert np.all(np.isnan(scan.true_ranges[~scan.valid]))


def test_a_wall_beyond_the_range_limit_is_no_echo_and_one_inside_is_measured():
    # A scanner barely tilted (0.5°): the central beam runs nearly level into a 1 m wall.
    mount = MountParams(tilt_rad=math.radians(0.5))
    for wall_x, echo in ((9.5, True), (10.3, False)):
        t = scene(Box(center=(wall_x + 0.5, 6.0), size=(1.0, 12.0), height=1.0), size=(14.0, 12.0))
        scan = Lms200Model(t, mount=mount, params=EXACT, seed=0).scan(Pose(1.5, 6.0, AXLE, 0, 0, 0))
        assert bool(scan.valid[90]) is echo
        if echo:
            # The bilinear face rises over the raster cell before the wall's first node.
            d = wall_x - 0.01 - (1.5 + mount.bracket_x_m)
            assert scan.ranges[90] == pytest.approx(d / math.cos(mount.tilt_rad), abs=0.02)
        else:
            assert scan.range_mm[90] == LMS_NO_ECHO_MM


def test_the_central_beam_hits_a_curb_face_at_the_analytic_range():
    # A 12 cm curb with its face at x = 4.28 (a node); the level robot at x = 1.86 sees it
    # with the central beam, which descends from the receiver at 10°. The bilinear face
    # rises from 0 at x = 4.26 to 0.12 at 4.28: z_face(x) = 0.12·(x − 4.26)/0.02.
    t = scene(Box(center=(8.14, 6.0), size=(7.72, 12.0), height=0.12))
    pose = Pose(1.86, 6.0, AXLE, 0.0, 0.0, 0.0)
    scan = Lms200Model(t, params=EXACT, seed=0).scan(pose)
    a = MOUNT.tilt_rad
    x0 = 1.86 + MOUNT.bracket_x_m + MOUNT.receiver_z_m * math.sin(a)  # receiver x
    z0 = receiver_height()
    # Ray: z = z0 − tan α·(x − x0); meets z_face where the two lines cross.
    k = 0.12 / 0.02
    x_hit = (z0 + math.tan(a) * x0 + k * 4.26) / (k + math.tan(a))
    assert 0.0 < z0 - math.tan(a) * (x_hit - x0) < 0.12  # on the face
    assert scan.ranges[90] == pytest.approx((x_hit - x0) / math.cos(a), abs=1e-6)
    # Without the curb the same beam would have reached the ground 2.6 m out.
    assert scan.ranges[90] < receiver_height() / math.sin(a) - 0.1


def test_a_spot_straddling_a_depth_edge_is_a_mixed_pixel_between_the_surfaces():
    # A tall box to the right of the robot's x axis (y < 6) 2 m ahead: beam 90 (β = 0)
    # runs along its left edge, beam 89 (β = −1°) hits its face, beam 91 the ground beyond.
    t = scene(Box(center=(3.5, 4.0), size=(1.0, 4.0), height=1.0), size=(8.0, 10.0), res=0.005)
    params = Lms200Params(range_noise_std_m=0.0, quantize_mm=False)
    scan = Lms200Model(t, params=params, seed=0).scan(Pose(1.0, 6.0, AXLE, 0.0, 0.0, 0.0))
    face, ground, mixed = scan.ranges[89], scan.ranges[91], scan.ranges[90]
    assert scan.valid[89] and scan.valid[90] and scan.valid[91]
    assert ground - face > 0.5
    assert face + 0.05 < mixed < ground - 0.05
    assert scan.mixed[90] and not scan.mixed[89] and not scan.mixed[91]
    # Paper Fig. 3: far more reflectivity than either surface (both ~75-130 here).
    r = scan.reflectivity.astype(int)
    assert r[90] > 200
    assert r[90] > max(r[89], r[91]) + 60


def test_flat_ground_reflectivity_follows_the_material_and_the_incidence_angle():
    for material in (0.3, 0.8):
        t = scene(size=(10.0, 10.0), reflectivity=material)
        scan = Lms200Model(t, params=EXACT, seed=0).scan(Pose(5.0, 5.0, AXLE, 0.0, 0.0, 0.0))
        incidence = math.pi / 2 - MOUNT.tilt_rad  # the central beam meets the ground at 10°
        want = round(255 * material * math.cos(incidence) ** EXACT.incidence_exponent)
        assert int(scan.reflectivity[90]) == want


def test_range_noise_has_the_configured_deviation_and_no_bias():
    t = Terrain.flat((20.0, 20.0))
    params = Lms200Params(range_noise_std_m=0.01, footprint_rays=1, quantize_mm=False)
    lidar = Lms200Model(t, params=params, seed=123)
    pose = Pose(10.0, 10.0, AXLE, 0.0, 0.0, 0.0)
    errors = []
    for _ in range(60):
        s = lidar.scan(pose)
        errors.append((s.ranges - s.true_ranges)[s.valid])
    e = np.concatenate(errors)
    n = e.size
    assert n > 5000
    assert abs(e.mean()) < 4 * 0.01 / math.sqrt(n)
    assert e.std() == pytest.approx(0.01, rel=0.05)


def test_quantised_ranges_are_whole_millimetres_and_equal_the_telegram_values():
    t = Terrain.flat((20.0, 20.0))
    scan = Lms200Model(t, seed=3).scan(Pose(10.0, 10.0, AXLE, 0.0, 0.0, 0.2))
    assert scan.range_mm.dtype == np.uint16 and scan.reflectivity.dtype == np.uint8
    assert np.array_equal(scan.ranges, scan.range_mm / 1000.0)
    assert np.array_equal(scan.valid, scan.range_mm < 8183)


def test_scans_are_reproducible_from_their_seed():
    t = Terrain.flat((20.0, 20.0))
    pose = Pose(10.0, 10.0, AXLE, 0.0, 0.0, 0.0)
    a = Lms200Model(t, seed=9).scan(pose)
    b = Lms200Model(t, seed=9).scan(pose)
    c = Lms200Model(t, seed=10).scan(pose)
    assert np.array_equal(a.ranges, b.ranges)
    assert not np.array_equal(a.ranges, c.ranges)


def test_noise_returns_lie_in_front_of_the_surface_and_are_flagged():
    t = Terrain.flat((20.0, 20.0))
    params = Lms200Params(noise_return_probability=1.0, range_noise_std_m=0.0, footprint_rays=1)
    scan = Lms200Model(t, params=params, seed=4).scan(Pose(10.0, 10.0, AXLE, 0.0, 0.0, 0.0))
    clean = Lms200Model(t, params=EXACT, seed=4).scan(Pose(10.0, 10.0, AXLE, 0.0, 0.0, 0.0))
    assert np.all(scan.valid) and np.all(scan.noise)
    both = clean.valid
    assert np.all(scan.ranges[both] <= clean.ranges[both] + 1e-3)
    r = scan.reflectivity.astype(int)
    assert np.all((r <= 52) | (r >= 216))
    assert not Lms200Model(t, seed=4).scan(Pose(10.0, 10.0, AXLE, 0.0, 0.0, 0.0)).noise.any()


def test_scans_without_noise_returns_share_a_noise_flag_array_nobody_can_write():
    # Such scans share one all-false array: writing into one scan's flags must fail
    # rather than mark noise returns in every other scan.
    t = Terrain.flat((20.0, 20.0))
    model = Lms200Model(t, seed=4, cast_beams=(15, 165))
    a = model.scan(Pose(10.0, 10.0, AXLE, 0.0, 0.0, 0.0))
    b = model.scan(Pose(10.0, 10.0, AXLE, 0.0, 0.0, 0.1))
    assert a.noise.shape == (181,) and not a.noise.any() and not b.noise.any()
    with pytest.raises(ValueError):
        a.noise[0] = True
    assert not b.noise.any()


def test_a_moving_robot_skews_the_scan_between_its_first_and_last_pose():
    t = Terrain.flat((20.0, 20.0))
    lidar = Lms200Model(t, params=EXACT, seed=0)
    first = Pose(10.0, 10.0, AXLE, 0.0, 0.0, 0.0)
    last = Pose(10.2, 10.0, AXLE, 0.0, math.radians(3.0), 0.3)
    skewed = lidar.scan(first, t=5.0, pose_end=last)
    at_first, at_last = lidar.scan(first), lidar.scan(last)
    assert skewed.ranges[0] == pytest.approx(at_first.ranges[0], abs=1e-9)
    assert skewed.ranges[180] == pytest.approx(at_last.ranges[180], abs=1e-9)
    assert skewed.beam_times[0] == 5.0
    assert skewed.beam_times[180] == pytest.approx(5.0 + 180 * (1 / 75) / 360)


def test_casting_only_some_beams_gives_the_same_returns_for_those_and_no_echo_elsewhere():
    # A moving, pitching, turning robot before a curb, a wall to its right: the central beams 15 … 165 cast
    # on their own (between the poses of their own first and last beams) equal the full
    # scan's, the noise included (same seed, same draws); the others read "no echo".
    t = scene(
        Box(center=(10.0, 9.0), size=(20.0, 6.0), height=0.12),
        Box(center=(10.5, 3.0), size=(0.2, 6.0), height=1.0),
        roughness=0.003,
    )  # a wall on the right
    first = Pose(8.0, 3.0, AXLE, 0.02, -0.03, 1.3)
    last = Pose(8.01, 3.02, AXLE, 0.025, -0.02, 1.35)
    full = Lms200Model(t, seed=3).scan(first, 0.0, last)
    part = Lms200Model(t, seed=3, cast_beams=(15, 165)).scan(first, 0.0, last)
    np.testing.assert_allclose(part.true_ranges[15:166], full.true_ranges[15:166], atol=1e-12)
    assert np.array_equal(part.range_mm[15:166], full.range_mm[15:166])
    assert np.array_equal(part.reflectivity[15:166], full.reflectivity[15:166])
    assert not part.valid[:15].any() and not part.valid[166:].any()
    assert np.all(part.range_mm[:15] == LMS_NO_ECHO_MM) and np.all(part.range_mm[166:] == LMS_NO_ECHO_MM)
    assert full.valid[:15].any()  # the full scan does see something there
    with pytest.raises(ValueError, match="cast_beams"):
        Lms200Model(t, cast_beams=(100, 20))


def test_bad_arguments_are_value_errors_naming_them():
    t = Terrain.flat((5.0, 5.0))
    with pytest.raises(ValueError, match="pose"):
        Lms200Model(t).scan((1.0, 1.0, 0.0))
    with pytest.raises(ValueError, match="pose"):
        Lms200Model(t).scan(Pose(math.nan, 1.0, 0.0))
    with pytest.raises(ValueError, match="footprint_rays"):
        Lms200Params(footprint_rays=3)
    with pytest.raises(ValueError, match="max_range_m"):
        Lms200Params(max_range_m=9.0)
    with pytest.raises(ValueError, match="terrain"):
        Lms200Model("flat")


def _reference_scan(lidar, pose, t, pose_end):
    """The scan through the NumPy device model (Lms200Model._measure), which the native
    path (one call for casting and the device side) must reproduce bit for bit."""
    from ptinav import _core
    from ptinav.sim.lidar import LMS_N_BEAMS, pose_between

    end = pose_end
    if lidar._cast is not None:
        lo, hi = lidar._cast
        pose, end = (
            pose_between(pose, end, lo / (LMS_N_BEAMS - 1)),
            pose_between(pose, end, hi / (LMS_N_BEAMS - 1)),
        )
    r, e, echo, mixed, _ = _core.sim_cast_scan(
        lidar.terrain._native,
        pose._native(),
        end._native(),
        lidar._native_mount,
        lidar._bearing_list,
        lidar._native_params,
    )
    if lidar._cast is not None:
        r, e, echo, mixed = lidar._scatter(r, e, echo, mixed)
    return lidar._measure(float(t), r, e, echo, mixed)


@pytest.mark.parametrize(
    "params, cast",
    [
        (Lms200Params(), (15, 165)),
        (Lms200Params(), None),
        (Lms200Params(quantize_mm=False, max_range_m=4.0, range_noise_std_m=0.05), (0, 120)),
    ],
)
def test_the_native_device_model_matches_the_numpy_one(params, cast):
    scn = Scenario(
        name="t",
        world=World(size=(10.0, 8.0), roughness=0.003, seed=4),
        start=Start((2.0, 4.0)),
        goal=Goal((8.0, 4.0)),
        limits=Limits(10.0),
        features=(
            Box(center=(4.0, 4.0), size=(0.4, 0.5), height=0.3, reflectivity=0.9),
            Box(center=(6.5, 4.0), size=(3.0, 8.0), height=0.12),
        ),
    )
    ground = Terrain.from_scenario(scn)
    fast = Lms200Model(ground, params=params, seed=9, cast_beams=cast)
    slow = Lms200Model(ground, params=params, seed=9, cast_beams=cast)
    rng = np.random.default_rng(2)
    seen = np.zeros(3, dtype=bool)  # valid, not valid, mixed: all cases met
    for _ in range(40):
        a = Pose(
            rng.uniform(1.0, 3.0),
            rng.uniform(2.0, 6.0),
            0.0975,
            rng.normal(0, 0.03),
            rng.normal(0, 0.03),
            rng.uniform(-0.6, 0.6),
        )
        b = Pose(a.x + 0.01, a.y, a.z, a.roll, a.pitch, a.yaw + 0.01)
        got, want = fast.scan(a, 1.5, pose_end=b), _reference_scan(slow, a, 1.5, b)
        for name in ("ranges", "reflectivity", "valid", "range_mm", "true_ranges", "mixed", "noise"):
            g, w = getattr(got, name), getattr(want, name)
            assert g.dtype == w.dtype and g.shape == w.shape, name
            np.testing.assert_array_equal(g, w, err_msg=name)
        seen |= [got.valid.any(), (~got.valid).any(), got.mixed.any()]
    assert seen.all()


def test_runs_of_mixed_pixels_seen_across_an_open_ramp_side_are_removed():
    # Benchmark world 23012616 (steep_ramp, docs/route.md): the robot drives beside a 15.6°
    # ramp with open sides and looks across its side edge toward the ramp's foot. Beams
    # that graze the edge are mixed pixels between the edge and the street beyond, several
    # in a row, and the paper's filter (isolated returns only) keeps them: 5–10 cm above
    # the street at the foot, where Eq. 14 keeps them for good. MixedPixelParams'
    # mixed_run_max_points removes them (docs/scan-preprocessing.md, "Runs of mixed pixels").
    from dataclasses import replace

    from ptinav.core import MixedPixelParams, preprocess_scan
    from ptinav.sim import Ramp

    t = scene(
        Ramp(center=(3.83, 7.79), size=(4.69, 2.9), rise=1.31, yaw_deg=90.0, reflectivity=0.55),
        size=(7.6, 13.4),
        reflectivity=0.45,
    )
    start = Pose(1.4, 7.7, AXLE, 0.0, 0.0, math.radians(-88.0))

    def high_returns_on_the_foot(mixed_run_max_points):
        lidar = Lms200Model(t, seed=7)
        params = MixedPixelParams(mixed_run_max_points=mixed_run_max_points)
        high = 0
        for y in np.arange(7.70, 7.30, -0.01):  # driving south beside the ramp's west side
            for pitch in (0.0, 0.01):
                pose = replace(start, y=float(y), pitch=pitch)
                s = lidar.scan(pose)
                keep = preprocess_scan(
                    s.ranges, s.reflectivity, s.valid, math.radians(1.0), mixed_pixel=params
                ).keep
                pts = scan_to_points(s.ranges[keep], lms_bearings()[keep], pose, MOUNT)
                foot = (pts[:, 0] > 2.45) & (pts[:, 0] < 5.2) & (pts[:, 1] > 4.8) & (pts[:, 1] < 5.6)
                h = np.array([t.height(x, y) for x, y in pts[foot, :2]])
                high += int(np.sum(pts[foot, 2] - h > 0.03))
        return high

    assert high_returns_on_the_foot(0) >= 10  # the paper's filter alone
    assert high_returns_on_the_foot(4) == 0
