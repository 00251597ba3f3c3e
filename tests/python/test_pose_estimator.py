"""Python face of the dead-reckoning pose estimator: closed-form paths, queries, argument
checks and properties of arbitrary sample streams."""

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from ptinav.core import Pose, PoseEstimator, PoseEstimatorParams


def test_constant_turn_traces_an_analytic_circle():
    w, v = 0.5, 0.4
    est = PoseEstimator(t=0.0)
    tg = 0.01 * np.arange(1, 1401)
    est.add_gyro_samples(tg, np.tile([0.0, 0.0, w], (tg.size, 1)))
    te = 0.1 * np.arange(1, 131) + 0.004
    dt = np.diff(np.concatenate([[0.0], te]))
    est.add_encoder_samples(te, v * dt, v * dt)
    p, psi, r = est.pose, w * te[-1], v / w
    assert p.x == pytest.approx(r * math.sin(psi), abs=1e-9)
    assert p.y == pytest.approx(r * (1 - math.cos(psi)), abs=1e-9)
    assert 0.0 <= p.yaw < 2 * math.pi
    assert est.distance_travelled == pytest.approx(v * te[-1], abs=1e-12)


def test_driving_up_a_ramp_pitched_nose_up_raises_z():
    gamma, v = math.atan(1 / 12), 0.5
    est = PoseEstimator(PoseEstimatorParams(history_s=10.0), Pose(pitch=-gamma), t=0.0)
    est.add_gyro_samples(0.01 * np.arange(1, 1001), np.zeros((1000, 3)))
    est.add_encoder_samples(0.1 * np.arange(1, 101), np.full(100, 0.05), np.full(100, 0.05))
    p = est.pose
    assert p.z == pytest.approx(10 * v * math.sin(gamma), abs=1e-12)
    assert p.x == pytest.approx(10 * v * math.cos(gamma), abs=1e-12)
    assert est.pose_at(5.0).z == pytest.approx(5 * v * math.sin(gamma), abs=1e-12)


def test_single_and_batch_samples_agree():
    a, b = PoseEstimator(t=0.0), PoseEstimator(t=0.0)
    rng = np.random.default_rng(3)
    tg = np.cumsum(rng.uniform(0.005, 0.02, 200))
    rates = rng.normal(0.0, 0.3, (200, 3))
    te = np.cumsum(rng.uniform(0.05, 0.15, 20))
    left, right = rng.uniform(0, 0.05, 20), rng.uniform(0, 0.05, 20)
    for t, w in zip(tg, rates):
        a.add_gyro(float(t), w)
    for t, dl, dr in zip(te, left, right):
        a.add_encoders(float(t), float(dl), float(dr))
    b.add_gyro_samples(tg, rates)
    b.add_encoder_samples(te, left, right)
    assert a.pose == b.pose
    poses, status = b.poses_at([0.5, 1.0, 1e3])
    assert poses.shape == (3, 6) and status.dtype == np.int8
    assert poses[0].tolist() == pytest.approx(list(vars(a.pose_at(0.5)).values()))
    assert b.query(1e3)[1] == "after"


def test_queries_report_how_they_were_answered():
    est = PoseEstimator(PoseEstimatorParams(max_extrapolation_s=0.1), t=0.0)
    est.add_gyro_samples(0.01 * np.arange(1, 101), np.tile([0.0, 0.0, 0.2], (100, 1)))
    est.add_encoder_samples(0.1 * np.arange(1, 11), np.full(10, 0.03), np.full(10, 0.03))
    assert est.query(0.55)[1] == "interpolated"
    assert est.query(-1.0)[1] == "before"
    assert est.query(1.05)[1] == "extrapolated"
    assert est.query(1.5)[1] == "after"
    assert est.query(1.05)[0].yaw == pytest.approx(0.2 * 1.05, abs=1e-12)
    assert (est.earliest_time, est.latest_time) == (0.0, pytest.approx(1.0))


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda e: e.add_gyro(0.1, [0.0, 0.0]), "rate"),
        (lambda e: e.add_gyro(0.1, [0.0, math.nan, 0.0]), "rate"),
        (lambda e: e.add_gyro(math.inf, [0.0, 0.0, 0.0]), "t"),
        (lambda e: e.add_gyro(-1.0, [0.0, 0.0, 0.0]), "not after"),
        (lambda e: e.add_encoders(0.0, 0.1, 0.1), "not after"),
        (lambda e: e.add_encoders(0.1, "a", 0.1), "left_m"),
        (lambda e: e.add_gyro_samples([0.1, 0.2], np.zeros((3, 3))), "rates"),
        (lambda e: e.add_encoder_samples([0.1, 0.2], [0.1], [0.1, 0.1]), "left_m"),
        (lambda e: e.reset(Pose(x=math.nan), 0.0), "pose.x"),
        (lambda e: e.pose_at(math.nan), "t"),
    ],
)
def test_bad_arguments_are_value_errors_naming_them(call, match):
    with pytest.raises(ValueError, match=match):
        call(PoseEstimator(t=0.0))


def test_non_monotonic_samples_are_rejected_and_change_nothing():
    est = PoseEstimator(t=0.0)
    est.add_gyro(0.2, [0.0, 0.0, 1.0])
    yaw = est.pose.yaw
    with pytest.raises(ValueError, match="not after"):
        est.add_gyro(0.1, [0.0, 0.0, 5.0])
    with pytest.raises(ValueError, match="not after"):
        est.add_gyro_samples([0.3, 0.25], np.zeros((2, 3)))  # the first is kept
    assert est.last_gyro_time == pytest.approx(0.3)
    assert est.pose.yaw == pytest.approx(yaw + 0.05)  # trapezoid of 1 and 0 rad/s over 0.1 s


def test_use_before_reset_is_a_runtime_error():
    est = PoseEstimator()
    assert not est.started
    with pytest.raises(RuntimeError, match="reset"):
        est.add_gyro(0.0, [0.0, 0.0, 0.0])
    with pytest.raises(RuntimeError, match="reset"):
        est.pose_at(0.0)
    with pytest.raises(ValueError, match="t"):
        PoseEstimator(pose=Pose())


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"history_s": 0.0}, "history_s"),
        ({"max_extrapolation_s": -1.0}, "max_extrapolation_s"),
        ({"history_s": math.nan}, "history_s"),
    ],
)
def test_impossible_parameters_are_value_errors(kwargs, match):
    with pytest.raises(ValueError, match=match):
        PoseEstimatorParams(**kwargs)


@settings(max_examples=50, deadline=None)
@given(
    gyro=st.lists(
        st.tuples(st.floats(1e-4, 0.5), st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3)), max_size=60
    ),
    enc=st.lists(st.tuples(st.floats(1e-4, 0.5), st.floats(-0.5, 0.5), st.floats(-0.5, 0.5)), max_size=30),
    queries=st.lists(st.floats(-5.0, 40.0), max_size=10),
)
def test_arbitrary_streams_give_finite_poses_with_wrapped_angles(gyro, enc, queries):
    est = PoseEstimator(PoseEstimatorParams(history_s=100.0), t=0.0)
    if gyro:
        est.add_gyro_samples(np.cumsum([g[0] for g in gyro]), np.array([g[1] for g in gyro]))
    if enc:
        est.add_encoder_samples(np.cumsum([e[0] for e in enc]), [e[1] for e in enc], [e[2] for e in enc])
    poses, status = est.poses_at(queries)
    assert np.all(np.isfinite(poses))
    assert np.all((poses[:, 5] >= 0.0) & (poses[:, 5] < 2 * math.pi))
    assert np.all((poses[:, 3] >= -math.pi) & (poses[:, 3] < math.pi))
    # Dead reckoning cannot go further than the wheels did.
    assert (
        np.linalg.norm([est.pose.x, est.pose.y, est.pose.z]) <= sum(abs(e[1] + e[2]) / 2 for e in enc) + 1e-9
    )
    assert set(status.tolist()) <= {0, 1, 2}
