// Dead-reckoning pose estimator: paths with closed-form solutions (circle, helix, ramp),
// interpolation, clamping and timestamp rules.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <stdexcept>

#include "ptinav/pose_estimator.hpp"

using namespace ptinav;

namespace {

// Feeds gyro samples at t = t0 + k·dt_gyro (k = 1 … n) of a constant body rate.
void feed_gyro(PoseEstimator& est, double t0, double dt, int n, const Eigen::Vector3d& w) {
  for (int k = 1; k <= n; ++k) est.add_gyro(t0 + k * dt, w);
}

}  // namespace

TEST(PoseEstimator, ConstantYawRateAndSpeedTraceAnAnalyticCircle) {
  // ω = 0.5 rad/s, v = 0.4 m/s: radius 0.8 m. Gyro at 100 Hz, encoders at 10 Hz with a
  // 4 ms offset; the wheels differ (a turn) but their mean is v·Δt.
  const double w = 0.5, v = 0.4, track = 0.33;
  PoseEstimator est;
  est.reset(Pose{}, 0.0);
  feed_gyro(est, 0.0, 0.01, 1400, Eigen::Vector3d(0, 0, w));
  double t_prev = 0.0;
  for (int k = 1; k <= 130; ++k) {
    const double t = 0.1 * k + 0.004, dt = t - t_prev;
    est.add_encoders(t, (v - w * track / 2) * dt, (v + w * track / 2) * dt);
    t_prev = t;
  }
  const Pose p = est.pose();
  const double psi = w * t_prev, r = v / w;
  EXPECT_NEAR(p.x, r * std::sin(psi), 1e-9);
  EXPECT_NEAR(p.y, r * (1.0 - std::cos(psi)), 1e-9);
  EXPECT_NEAR(p.z, 0.0, 1e-12);
  EXPECT_NEAR(est.pose_at(t_prev).yaw, wrap_2pi(psi), 1e-9);
  EXPECT_NEAR(est.distance_travelled(), v * t_prev, 1e-12);
  // More than one full turn: yaw wrapped into [0, 2π).
  EXPECT_GT(psi, kTwoPi);
  EXPECT_GE(est.pose_at(t_prev).yaw, 0.0);
  EXPECT_LT(est.pose_at(t_prev).yaw, kTwoPi);
}

TEST(PoseEstimator, InterleavedStreamsGiveTheSameCircleAsSortedOnes) {
  // The same circle, but the samples arrive in time order, so every encoder sample finds
  // the gyro up to 10 ms behind it (its end attitude is clamped to the newest gyro sample).
  const double w = 0.5, v = 0.4;
  PoseEstimator est;
  est.reset(Pose{}, 0.0);
  int kg = 1, ke = 1;
  double t_prev = 0.0;
  while (ke <= 130) {
    const double tg = 0.01 * kg, te = 0.1 * ke + 0.004;
    if (tg <= te) {
      est.add_gyro(tg, Eigen::Vector3d(0, 0, w));
      ++kg;
    } else {
      est.add_encoders(te, v * (te - t_prev), v * (te - t_prev));
      t_prev = te;
      ++ke;
    }
  }
  const Pose p = est.pose();
  const double psi = w * t_prev, r = v / w;
  EXPECT_NEAR(p.x, r * std::sin(psi), 2e-3);
  EXPECT_NEAR(p.y, r * (1.0 - std::cos(psi)), 2e-3);
}

TEST(PoseEstimator, ConstantBodyRatesWhilePitchedClimbAHelix) {
  // Pitched nose up by 0.1 rad (climbing) and turning about the vertical at Ω: the body
  // rates are ω = (−sin θ·Ω, 0, cos θ·Ω), a fixed point of the ZYX kinematic equations
  // (φ̇ = θ̇ = 0, ψ̇ = Ω). The path is a helix of radius v·cos θ/Ω rising at −v·sin θ.
  const double theta = -0.1, omega = 0.3, v = 0.5;
  Pose start;
  start.pitch = theta;
  PoseEstimator est;
  est.reset(start, 0.0);
  feed_gyro(est, 0.0, 0.01, 2000, Eigen::Vector3d(-std::sin(theta) * omega, 0.0, std::cos(theta) * omega));
  for (int k = 1; k <= 400; ++k) est.add_encoders(0.05 * k, v * 0.05, v * 0.05);
  const Pose p = est.pose();
  const double t = 20.0, psi = omega * t, r = v * std::cos(theta) / omega;
  EXPECT_NEAR(p.roll, 0.0, 1e-12);
  EXPECT_NEAR(p.pitch, theta, 1e-12);
  EXPECT_NEAR(p.yaw, wrap_2pi(psi), 1e-9);
  EXPECT_NEAR(p.x, r * std::sin(psi), 1e-5);
  EXPECT_NEAR(p.y, r * (1.0 - std::cos(psi)), 1e-5);
  // Chord factor of a tangent turning by Δ ≈ cos θ·Ω·Δt shortens each rise by Δ²/24.
  EXPECT_NEAR(p.z, -v * std::sin(theta) * t, 1e-4);
  EXPECT_GT(p.z, 0.99);  // climbing: nose-up pitch is negative in REP-103
}

TEST(PoseEstimator, ClimbingARampWithNoseUpPitchRaisesZByTheRise) {
  // A 1:12 wheelchair ramp, γ = atan(1/12). At v = 0.5 m/s: 2 s flat, 1 s pitching nose up
  // at γ/s (θ̇ = ωy = −γ: with R = Rz·Ry·Rx a positive θ tips x toward −z, so uphill is
  // negative pitch), 6 s on the ramp, 1 s pitching back, 2 s flat.
  const double gamma = std::atan(1.0 / 12.0), v = 0.5;
  PoseEstimatorParams params;
  params.history_s = 20.0;  // keep the whole run for the queries below
  PoseEstimator est(params);
  est.reset(Pose{}, 0.0);
  auto rate_y = [&](double t) {
    if (t >= 2.0 && t < 3.0) return -gamma;
    if (t >= 9.0 && t < 10.0) return gamma;
    return 0.0;
  };
  // Gyro samples halfway between the breakpoints: the linear rate between two samples
  // then integrates each step of θ̇ exactly.
  for (int k = 0; k < 1200; ++k) {
    const double t = 0.005 + 0.01 * k;
    est.add_gyro(t, Eigen::Vector3d(0.0, rate_y(t), 0.0));
  }
  for (int k = 1; k <= 240; ++k) est.add_encoders(0.05 * k, v * 0.05, v * 0.05);
  // ∫ v cos θ and ∫ −v sin θ over the five phases (θ linear in the transitions).
  const double x = 2.0 + 2.0 * v * std::sin(gamma) / gamma + 6.0 * v * std::cos(gamma);
  const double z = 2.0 * v * (1.0 - std::cos(gamma)) / gamma + 6.0 * v * std::sin(gamma);
  const Pose p = est.pose_at(12.0);
  EXPECT_NEAR(p.x, x, 2e-5);
  EXPECT_NEAR(p.y, 0.0, 1e-12);
  EXPECT_NEAR(p.z, z, 2e-5);
  EXPECT_NEAR(p.pitch, 0.0, 1e-12);
  // On the ramp the body is pitched −γ and rises at v·sin γ.
  const Pose on_ramp = est.pose_at(6.0);
  EXPECT_NEAR(on_ramp.pitch, -gamma, 1e-12);
  EXPECT_NEAR(est.pose_at(7.0).z - on_ramp.z, v * std::sin(gamma), 1e-9);
}

TEST(PoseEstimator, PoseAtMidTimestampsInterpolatesLinearly) {
  // Straight line at yaw 1 rad: x(t) = v t cos 1, y(t) = v t sin 1, exact between knots.
  const double v = 0.4;
  Pose start;
  start.yaw = 1.0;
  PoseEstimator est;
  est.reset(start, 10.0);
  feed_gyro(est, 10.0, 0.01, 100, Eigen::Vector3d::Zero());
  for (int k = 1; k <= 10; ++k) est.add_encoders(10.0 + 0.1 * k, v * 0.1, v * 0.1);
  PoseQuery q = PoseQuery::kAfter;
  const Pose p = est.pose_at(10.4567, &q);
  EXPECT_EQ(q, PoseQuery::kInterpolated);
  EXPECT_NEAR(p.x, v * 0.4567 * std::cos(1.0), 1e-12);
  EXPECT_NEAR(p.y, v * 0.4567 * std::sin(1.0), 1e-12);
  EXPECT_NEAR(p.yaw, 1.0, 1e-15);
}

TEST(PoseEstimator, InterpolationWrapsYawAndRollTheShortWay) {
  // Yaw from 6.2 rad at +0.5 rad/s crosses 2π near t = 0.166 s; roll from 3.1 rad at
  // +0.5 rad/s crosses +π (to −π) near t = 0.083 s. Gyro at 20 Hz: knots 50 ms apart.
  Pose start;
  start.yaw = 6.2;
  PoseEstimator est;
  est.reset(start, 0.0);
  // Level attitude: ψ̇ = ωz. Roll is checked in a second estimator (φ̇ = ωx at θ = 0).
  feed_gyro(est, 0.0, 0.05, 10, Eigen::Vector3d(0, 0, 0.5));
  for (double t : {0.16, 0.17, 0.175, 0.2, 0.2345}) {
    const Pose p = est.pose_at(t);
    EXPECT_NEAR(p.yaw, wrap_2pi(6.2 + 0.5 * t), 1e-12) << t;
    EXPECT_GE(p.yaw, 0.0);
    EXPECT_LT(p.yaw, kTwoPi);
  }
  Pose rolled;
  rolled.roll = 3.1;
  PoseEstimator r;
  r.reset(rolled, 0.0);
  feed_gyro(r, 0.0, 0.05, 10, Eigen::Vector3d(0.5, 0, 0));  // pitch 0: φ̇ = ωx
  for (double t : {0.06, 0.075, 0.09, 0.2345}) {
    const Pose p = r.pose_at(t);
    EXPECT_NEAR(p.roll, wrap_pi(3.1 + 0.5 * t), 1e-12) << t;
  }
}

TEST(PoseEstimator, QueriesOutsideTheHistoryAreClampedAndReported) {
  PoseEstimator est;
  est.reset(Pose{}, 0.0);
  feed_gyro(est, 0.0, 0.01, 100, Eigen::Vector3d(0, 0, 0.2));
  for (int k = 1; k <= 10; ++k) est.add_encoders(0.1 * k, 0.03, 0.03);
  PoseQuery q = PoseQuery::kInterpolated;
  const Pose late = est.pose_at(1.5, &q);
  EXPECT_EQ(q, PoseQuery::kAfter);
  EXPECT_NEAR(late.yaw, 0.2, 1e-12);  // the newest gyro sample, t = 1.0 s
  EXPECT_DOUBLE_EQ(late.x, est.pose().x);
  est.pose_at(-0.5, &q);
  EXPECT_EQ(q, PoseQuery::kBefore);
  EXPECT_DOUBLE_EQ(est.pose_at(-0.5).x, 0.0);
  EXPECT_DOUBLE_EQ(est.earliest_time(), 0.0);
  EXPECT_DOUBLE_EQ(est.latest_time(), 1.0);
  // Position known to t = 1.0 but attitude only to 0.9: the query at 0.95 is clamped.
  PoseEstimator lag;
  lag.reset(Pose{}, 0.0);
  feed_gyro(lag, 0.0, 0.01, 90, Eigen::Vector3d(0, 0, 0.2));
  for (int k = 1; k <= 10; ++k) lag.add_encoders(0.1 * k, 0.03, 0.03);
  lag.pose_at(0.95, &q);
  EXPECT_EQ(q, PoseQuery::kAfter);
  EXPECT_DOUBLE_EQ(lag.latest_time(), 0.9);
}

TEST(PoseEstimator, ExtrapolatesWithinItsLimitThenClamps) {
  PoseEstimatorParams params;
  params.max_extrapolation_s = 0.2;
  PoseEstimator est(params);
  est.reset(Pose{}, 0.0);
  feed_gyro(est, 0.0, 0.01, 100, Eigen::Vector3d(0, 0, 0.2));
  for (int k = 1; k <= 10; ++k) est.add_encoders(0.1 * k, 0.03, 0.03);  // 0.3 m/s along ≈ x
  PoseQuery q = PoseQuery::kInterpolated;
  const Pose now = est.pose_at(1.0);
  const Pose ahead = est.pose_at(1.1, &q);
  EXPECT_EQ(q, PoseQuery::kExtrapolated);
  EXPECT_NEAR(ahead.yaw, 0.2 + 0.2 * 0.1, 1e-12);
  const Pose before = est.pose_at(0.9);
  EXPECT_NEAR(ahead.x - now.x, now.x - before.x, 1e-12);  // the newest interval's velocity
  const Pose far = est.pose_at(5.0, &q);
  EXPECT_EQ(q, PoseQuery::kAfter);
  EXPECT_NEAR(far.yaw, 0.2 + 0.2 * 0.2, 1e-12);  // held at the end of the 0.2 s horizon
}

TEST(PoseEstimator, HistoryIsBounded) {
  PoseEstimatorParams params;
  params.history_s = 2.0;
  PoseEstimator est(params);
  est.reset(Pose{}, 0.0);
  feed_gyro(est, 0.0, 0.01, 2000, Eigen::Vector3d(0, 0, 0.1));
  for (int k = 1; k <= 200; ++k) est.add_encoders(0.1 * k, 0.01, 0.01);
  EXPECT_NEAR(est.earliest_time(), 18.0, 0.1 + 1e-9);
  EXPECT_LE(est.earliest_time(), 18.0);
  PoseQuery q = PoseQuery::kInterpolated;
  est.pose_at(17.0, &q);
  EXPECT_EQ(q, PoseQuery::kBefore);
  est.pose_at(18.5, &q);
  EXPECT_EQ(q, PoseQuery::kInterpolated);
  EXPECT_NEAR(est.pose_at(18.5).yaw, 1.85, 1e-9);
}

TEST(PoseEstimator, AStalledStreamDoesNotGrowTheHistoryWithoutBound) {
  PoseEstimator est;
  est.reset(Pose{}, 0.0);  // the encoders never deliver: latest_time() stays 0
  const int n = static_cast<int>(kMaxHistorySamples) + 1000;
  feed_gyro(est, 0.0, 0.01, n, Eigen::Vector3d(0, 0, 0.01));
  EXPECT_NEAR(est.earliest_time(), 0.01 * (n - static_cast<int>(kMaxHistorySamples) + 1), 1e-6);
  PoseQuery q = PoseQuery::kInterpolated;
  est.pose_at(1.0, &q);
  EXPECT_EQ(q, PoseQuery::kBefore);
}

TEST(PoseEstimator, FirstGyroIntervalHoldsTheFirstRateUnlessOneCameAtTheResetTime) {
  PoseEstimator a;
  a.reset(Pose{}, 5.0);
  a.add_gyro(5.1, Eigen::Vector3d(0, 0, 1.0));
  EXPECT_NEAR(a.pose().yaw, 0.1, 1e-15);
  PoseEstimator b;
  b.reset(Pose{}, 5.0);
  b.add_gyro(5.0, Eigen::Vector3d(0, 0, 0.0));
  b.add_gyro(5.1, Eigen::Vector3d(0, 0, 1.0));
  EXPECT_NEAR(b.pose().yaw, 0.05, 1e-15);  // trapezoid of 0 and 1 rad/s over 0.1 s
}

TEST(PoseEstimator, BadTimestampsAndSamplesAreRejected) {
  PoseEstimator est;
  EXPECT_THROW(est.add_gyro(0.0, Eigen::Vector3d::Zero()), std::logic_error);
  EXPECT_THROW(est.add_encoders(0.0, 0.0, 0.0), std::logic_error);
  EXPECT_THROW(est.pose_at(0.0), std::logic_error);
  est.reset(Pose{}, 1.0);
  est.add_gyro(1.02, Eigen::Vector3d(0, 0, 0.5));
  const Pose before = est.pose();
  EXPECT_THROW(est.add_gyro(1.01, Eigen::Vector3d::Zero()), std::invalid_argument);
  EXPECT_THROW(est.add_gyro(1.02, Eigen::Vector3d::Zero()), std::invalid_argument);
  EXPECT_THROW(est.add_gyro(std::nan(""), Eigen::Vector3d::Zero()), std::invalid_argument);
  EXPECT_THROW(est.add_gyro(1.03, Eigen::Vector3d(0, std::nan(""), 0)), std::invalid_argument);
  EXPECT_THROW(est.add_encoders(0.5, 0.0, 0.0), std::invalid_argument);  // before the reset
  EXPECT_THROW(est.add_encoders(1.0, 0.0, 0.0), std::invalid_argument);  // at the reset
  EXPECT_THROW(est.add_encoders(1.1, std::numeric_limits<double>::infinity(), 0.0), std::invalid_argument);
  EXPECT_THROW(est.pose_at(std::nan("")), std::invalid_argument);
  // Rejected samples leave the state alone; an encoder sample older than the newest gyro
  // sample is fine (the streams are independent).
  EXPECT_DOUBLE_EQ(est.pose().yaw, before.yaw);
  EXPECT_NO_THROW(est.add_encoders(1.01, 0.01, 0.01));
  Pose bad;
  bad.x = std::nan("");
  EXPECT_THROW(est.reset(bad, 0.0), std::invalid_argument);
  PoseEstimatorParams p;
  p.history_s = 0.0;
  EXPECT_THROW(PoseEstimator{p}, std::invalid_argument);
}

TEST(PoseEstimator, ResetStartsAgainFromTheGivenPose) {
  PoseEstimator est;
  est.reset(Pose{}, 0.0);
  feed_gyro(est, 0.0, 0.01, 50, Eigen::Vector3d(0, 0, 1.0));
  est.add_encoders(0.5, 0.2, 0.2);
  const Pose start{1.0, 2.0, 0.3, 0.01, -0.02, 3.0};
  est.reset(start, 0.2);  // earlier than before: a new run
  const Pose p = est.pose_at(0.2);
  EXPECT_DOUBLE_EQ(p.x, 1.0);
  EXPECT_DOUBLE_EQ(p.z, 0.3);
  EXPECT_DOUBLE_EQ(p.yaw, 3.0);
  EXPECT_DOUBLE_EQ(est.distance_travelled(), 0.0);
  est.add_encoders(0.3, 0.1, 0.1);  // along body x at yaw 3, pitch −0.02, roll 0.01
  EXPECT_NEAR(est.pose().x, 1.0 + 0.1 * std::cos(-0.02) * std::cos(3.0), 1e-12);
  EXPECT_NEAR(est.pose().z, 0.3 - 0.1 * std::sin(-0.02), 1e-12);
}
