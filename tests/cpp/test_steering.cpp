// Steering (paper §6, ref. [14]; docs/steering.md): valleys, hysteresis, the winning valley,
// velocity rules, limits, stopping — and the default thresholds against the histograms
// of a curb, ramps and flat ground (docs/steering.md).
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "ptinav/polar_histogram.hpp"
#include "ptinav/steering.hpp"

using namespace ptinav;

namespace {

constexpr double kXi = kTwoPi / 72;

Eigen::VectorXd free_histogram() { return Eigen::VectorXd::Zero(72); }

// Blocks sectors a … b (inclusive, counter-clockwise, may wrap) with a PTI far above τ_high.
void block(Eigen::VectorXd& h, int a, int b, double value = 1e7) {
  for (int k = a;; k = (k + 1) % 72) {
    h[k] = value;
    if (k == b) break;
  }
}

Pose at(double x, double y, double yaw) {
  Pose p;
  p.x = x;
  p.y = y;
  p.yaw = yaw;
  return p;
}

}  // namespace

TEST(FindValleys, AllFreeIsOneValleyAndAllBlockedIsNone) {
  const auto all_free = find_valleys(std::vector<std::uint8_t>(72, 0));
  ASSERT_EQ(all_free.size(), 1u);
  EXPECT_EQ(all_free[0].start_sector, 0);
  EXPECT_EQ(all_free[0].end_sector, 71);
  EXPECT_TRUE(find_valleys(std::vector<std::uint8_t>(72, 1)).empty());
}

TEST(FindValleys, ARunThroughSectorZeroIsOneValley) {
  std::vector<std::uint8_t> b(72, 0);
  for (int k = 10; k <= 20; ++k) b[k] = 1;
  for (int k = 40; k <= 41; ++k) b[k] = 1;
  const auto v = find_valleys(b);
  ASSERT_EQ(v.size(), 2u);
  EXPECT_EQ(v[0].start_sector, 21);
  EXPECT_EQ(v[0].end_sector, 39);
  EXPECT_EQ(v[1].start_sector, 42);
  EXPECT_EQ(v[1].end_sector, 9);  // wraps: 42 … 71, 0 … 9
  EXPECT_EQ(valley_width(v[1], 72), 40);
  EXPECT_EQ(valley_width(v[0], 72), 19);
}

TEST(BinaryHistogram, SectorsBetweenTheThresholdsKeepTheirState) {
  std::vector<std::uint8_t> b;
  Eigen::VectorXd h(3);
  h << 5.0, 15.0, 25.0;  // low = 10, high = 20
  update_binary_histogram(h, 10.0, 20.0, b);
  EXPECT_EQ(b, (std::vector<std::uint8_t>{0, 0, 1}));  // the middle one starts free
  h << 15.0, 25.0, 15.0;
  update_binary_histogram(h, 10.0, 20.0, b);
  EXPECT_EQ(b, (std::vector<std::uint8_t>{0, 1, 1}));  // 15 keeps 0 and 1; 25 blocks
  h << 5.0, 15.0, 9.0;
  update_binary_histogram(h, 10.0, 20.0, b);
  EXPECT_EQ(b, (std::vector<std::uint8_t>{0, 1, 0}));  // below low frees
}

TEST(Steering, HysteresisKeepsASectorBlockedUntilItFallsBelowTheLowThreshold) {
  Steering st;
  const SteeringParams& p = st.params();
  Eigen::VectorXd h = free_histogram();
  h[0] = 0.5 * (p.threshold_low + p.threshold_high);
  SteeringCommand c = st.step(h, at(0, 0, 0), 5, 0, 0.1);
  EXPECT_EQ(c.blocked_sectors[0], 0);  // between the thresholds, initially free
  h[0] = 1.01 * p.threshold_high;
  c = st.step(h, at(0, 0, 0), 5, 0, 0.1);
  EXPECT_EQ(c.blocked_sectors[0], 1);
  h[0] = 0.5 * (p.threshold_low + p.threshold_high);
  c = st.step(h, at(0, 0, 0), 5, 0, 0.1);
  EXPECT_EQ(c.blocked_sectors[0], 1);  // still blocked
  h[0] = 0.99 * p.threshold_low;
  c = st.step(h, at(0, 0, 0), 5, 0, 0.1);
  EXPECT_EQ(c.blocked_sectors[0], 0);
  st.reset();
  h[0] = 0.5 * (p.threshold_low + p.threshold_high);
  c = st.step(h, at(0, 0, 0), 5, 0, 0.1);
  EXPECT_EQ(c.blocked_sectors[0], 0);  // reset forgets the state
}

TEST(Steering, AllFreeHeadsStraightForTheTarget) {
  Steering st;
  const SteeringCommand c = st.step(free_histogram(), at(1, 1, 0.3), 4, 5, 0.1);
  EXPECT_NEAR(c.target_direction_rad, std::atan2(4.0, 3.0), 1e-12);
  EXPECT_NEAR(c.heading_rad, c.target_direction_rad, 1e-12);
  EXPECT_EQ(c.winning_valley, 0);
  EXPECT_FALSE(c.blocked);
  EXPECT_FALSE(c.reached);
}

TEST(Steering, WinningValleyIsTheOneNearestTheTarget) {
  // Free: 10 … 19 (narrow, 10 sectors) and 30 … 59 (wide, 30 sectors); the target at 40°
  // (sector 8) is 10° from the narrow valley's border (50°) and 110° from the wide one's
  // (150°). With the robot facing 45° the narrow valley wins: cost of its centre (75°)
  // 5·35° + 2·30° + 2·30° against 5·150° + 2·145° + 2·145° for the wide one's 190°.
  Eigen::VectorXd h = free_histogram();
  block(h, 60, 9);
  block(h, 20, 29);
  Steering st;
  const double target = deg2rad(40);
  SteeringCommand c = st.step(h, at(0, 0, deg2rad(45)), 10 * std::cos(target), 10 * std::sin(target), 0.1);
  ASSERT_EQ(c.valleys.size(), 2u);
  EXPECT_EQ(c.winning_valley_start, 10);
  EXPECT_EQ(c.winning_valley_end, 19);
  EXPECT_NEAR(c.heading_rad, 15 * kXi, 1e-12);  // (10 + 20)/2 sectors = 75°
  // A target at 200° lies inside the wide valley (150° … 300°), more than s_max/2 = 40°
  // from both borders: the heading is the target itself.
  st.reset();
  const double t2 = deg2rad(200);
  c = st.step(h, at(0, 0, deg2rad(190)), 10 * std::cos(t2), 10 * std::sin(t2), 0.1);
  EXPECT_EQ(c.winning_valley_start, 30);
  EXPECT_NEAR(c.heading_rad, t2, 1e-12);
}

TEST(Steering, WideValleyOffersItsBordersMovedHalfSmaxInside) {
  // Free 0 … 39 (200°); target at 300° is outside: the candidates are 40° and 160°; 40°
  // is nearer the target (100° vs 140°) and the yaw (0°).
  Eigen::VectorXd h = free_histogram();
  block(h, 40, 71);
  Steering st;
  const double t = deg2rad(300);
  const SteeringCommand c = st.step(h, at(0, 0, 0), 10 * std::cos(t), 10 * std::sin(t), 0.1);
  ASSERT_EQ(c.candidate_headings_rad.size(), 2u);
  EXPECT_NEAR(c.candidate_headings_rad[0], deg2rad(40), 1e-12);
  EXPECT_NEAR(c.candidate_headings_rad[1], deg2rad(160), 1e-12);
  EXPECT_NEAR(c.heading_rad, deg2rad(40), 1e-12);
}

TEST(Steering, SpeedFallsAsThePtiOfTheHeadingRises) {
  // Straight ahead toward the target, so ω = 0 and only the PTI term acts; run long
  // enough for v to settle past the acceleration limit.
  double previous = 1e9;
  const SteeringParams p;
  for (double frac : {0.0, 0.25, 0.5, 0.7}) {
    Steering st;
    Eigen::VectorXd h = Eigen::VectorXd::Constant(72, frac * p.threshold_low);
    SteeringCommand c;
    for (int i = 0; i < 50; ++i) c = st.step(h, at(0, 0, 0), 50, 0, 0.1);
    const double expected = p.max_speed_mps * (1.0 - frac * p.threshold_low / p.stop_pti);
    EXPECT_NEAR(c.v_mps, expected, 1e-12) << frac;
    EXPECT_LT(c.v_mps, previous);
    previous = c.v_mps;
  }
}

TEST(Steering, SpeedFallsAsTheTurnRateGrows) {
  // Heading 15° left of the yaw: ω = k·15° (below ω_max); v = v_max·(1 − |ω|/ω_max).
  SteeringParams p;
  p.max_turn_accel_radps2 = 1e3;  // no ramp, to isolate the rule
  p.max_accel_mps2 = 1e3;
  Steering st(p);
  const double t = deg2rad(15);
  const SteeringCommand c = st.step(free_histogram(), at(0, 0, 0), 50 * std::cos(t), 50 * std::sin(t), 0.1);
  const double w = p.heading_gain_per_s * t;
  ASSERT_LT(w, p.max_turn_rate_radps);
  EXPECT_NEAR(c.omega_radps, w, 1e-12);
  EXPECT_NEAR(c.v_mps, p.max_speed_mps * (1.0 - w / p.max_turn_rate_radps), 1e-12);
}

TEST(Steering, TurnsInPlaceWhenTheHeadingErrorIsLarge) {
  Steering st;
  SteeringCommand c;
  for (int i = 0; i < 20; ++i) c = st.step(free_histogram(), at(0, 0, 0), -5, 0.5, 0.1);  // target behind
  EXPECT_EQ(c.v_mps, 0.0);
  EXPECT_NEAR(std::abs(c.omega_radps), st.params().max_turn_rate_radps, 1e-12);
}

TEST(Steering, NeverDrivesAlongABlockedSector) {
  // Only sectors 2 … 5 (10° … 30°) are free: the heading is their centre, 20°, within the
  // turn-in-place angle of the yaw 0°; but the robot's own direction is blocked, so it
  // turns in place toward the heading (v = 0) until its yaw lies in a free sector.
  Eigen::VectorXd h = free_histogram();
  block(h, 6, 1);
  SteeringParams p;
  p.max_turn_accel_radps2 = 1e3;
  p.max_accel_mps2 = 1e3;
  Steering st(p);
  SteeringCommand c = st.step(h, at(0, 0, 0), 10, 0, 0.1);
  EXPECT_NEAR(c.heading_rad, deg2rad(20), 1e-12);
  EXPECT_TRUE(c.blocked_sectors[0]);
  EXPECT_EQ(c.v_mps, 0.0);
  EXPECT_NEAR(c.omega_radps, p.heading_gain_per_s * deg2rad(20), 1e-12);
  // With the yaw at 12° (sector 2, free) it drives: v = v_max·(1 − |ω|/ω_max).
  c = st.step(h, at(0, 0, deg2rad(12)), 10, 0, 0.1);
  const double w = p.heading_gain_per_s * deg2rad(8);
  EXPECT_NEAR(c.omega_radps, w, 1e-12);
  EXPECT_NEAR(c.v_mps, p.max_speed_mps * (1.0 - w / p.max_turn_rate_radps), 1e-12);
}

TEST(Steering, BrakesStraightBeforeTurningInPlace) {
  // Driving straight at full speed, the target jumps behind (a heading error above
  // turn_in_place_rad): ω stays 0 while v falls at a_max·dt, and the pivot starts once v is
  // down to pivot_speed_mps.
  Steering st;
  const SteeringParams& p = st.params();
  SteeringCommand c;
  for (int i = 0; i < 40; ++i) c = st.step(free_histogram(), at(0, 0, 0), 50, 0, 0.1);
  ASSERT_NEAR(c.v_mps, p.max_speed_mps, 1e-12);
  double v_prev = c.v_mps;
  int braking_steps = 0;
  for (int i = 0; i < 40; ++i) {
    c = st.step(free_histogram(), at(0, 0, 0), -50, 1, 0.1);
    if (v_prev > p.pivot_speed_mps) {
      EXPECT_EQ(c.omega_radps, 0.0) << i;
      EXPECT_NEAR(c.v_mps, std::max(0.0, v_prev - p.max_accel_mps2 * 0.1), 1e-12) << i;
      ++braking_steps;
    } else {
      EXPECT_LT(c.v_mps, p.pivot_speed_mps);  // still slowing down, to 0
      EXPECT_GT(c.omega_radps, 0.0) << i;     // the target at ~179° is to the left
      break;
    }
    v_prev = c.v_mps;
  }
  // 0.4 m/s down to 0.05 m/s at 0.03 m/s per step: 12 steps.
  EXPECT_EQ(braking_steps, 12);
}

TEST(ClimbGuard, GradeOnTheRobotsOwnPlaneHasTheClosedForm) {
  // Pitched θ (nose up: θ < 0) on a plane rising along its yaw 30°: heading ρ climbs
  // atan(−tan θ·cos(ρ − ψ)) (docs/traversability.md, the ramp closed form).
  Pose pose;
  pose.pitch = deg2rad(-15.0);
  pose.yaw = deg2rad(30.0);
  for (double rho : {0.0, 30.0, 75.0, 120.0, 210.0, 300.0}) {
    const double expected = std::atan(std::tan(deg2rad(15.0)) * std::cos(deg2rad(rho - 30.0)));
    EXPECT_NEAR(climb_on_own_plane(pose, deg2rad(rho)), expected, 1e-12) << rho;
  }
  // Rolled right side up (φ < 0: REP-103, the left side lower) on level yaw 0: heading
  // −90° (to the robot's right) climbs.
  Pose rolled;
  rolled.roll = deg2rad(-10.0);
  EXPECT_NEAR(climb_on_own_plane(rolled, deg2rad(-90.0)), deg2rad(10.0), 1e-12);
  EXPECT_NEAR(climb_on_own_plane(rolled, deg2rad(90.0)), -deg2rad(10.0), 1e-12);
  EXPECT_NEAR(climb_on_own_plane(rolled, 0.0), 0.0, 1e-12);
}

TEST(ClimbGuard, BlocksTheHeadingsTooSteepOnTheRobotsPlaneForThatStepOnly) {
  // On a 15° plane, facing up it (yaw 0): every sector within ~34° of the fall line climbs
  // more than max_climb_rad (12.5°) and is blocked although the PTI is free; 45° off it is
  // free. Back on level ground the same sectors are free again (no hysteresis).
  Steering st;
  Pose pose;
  pose.pitch = deg2rad(-15.0);
  SteeringCommand c = st.step(free_histogram(), pose, 10, 0, 0.1);
  EXPECT_GT(c.climb_guard_sectors, 0);
  for (int k : {0, 1, 5, 70, 71, 66}) EXPECT_TRUE(c.blocked_sectors[k]) << k;  // 0° … ±30°
  for (int k : {9, 62, 18, 54, 36}) EXPECT_FALSE(c.blocked_sectors[k]) << k;   // 45°, 90°, down
  EXPECT_EQ(c.v_mps, 0.0);                                                     // its own direction is blocked
  const double h = std::abs(angle_diff(c.heading_rad, 0.0));
  EXPECT_GT(h, deg2rad(30.0));  // it turns away from the fall line
  c = st.step(free_histogram(), at(0, 0, 0), 10, 0, 0.1);
  EXPECT_EQ(c.climb_guard_sectors, 0);
  EXPECT_TRUE(c.valleys.size() == 1 && valley_width(c.valleys[0], 72) == 72);
}

TEST(Steering, StopsWithinTheGoalTolerance) {
  Steering st;
  SteeringCommand c;
  for (int i = 0; i < 30; ++i) c = st.step(free_histogram(), at(0, 0, 0), 5, 0, 0.1);
  ASSERT_GT(c.v_mps, 0.0);
  c = st.step(free_histogram(), at(4.75, 0.1, 0), 5, 0, 0.1);
  EXPECT_TRUE(c.reached);
  EXPECT_EQ(c.v_mps, 0.0);
  EXPECT_EQ(c.omega_radps, 0.0);
  EXPECT_EQ(st.last_v_mps(), 0.0);
}

TEST(Steering, NothingFreeStopsAndTurnsSlowlyTowardTheLeastBlockedSector) {
  Steering st;
  SteeringCommand c;
  for (int i = 0; i < 30; ++i) c = st.step(free_histogram(), at(0, 0, 0), 5, 0, 0.1);
  ASSERT_GT(c.v_mps, 0.0);
  Eigen::VectorXd h = Eigen::VectorXd::Constant(72, 1e7);
  h[20] = 2e5;  // still above τ_high, but the least blocked: 100° … 105°, to the left
  for (int i = 0; i < 10; ++i) c = st.step(h, at(0, 0, 0), 5, 0, 0.1);
  EXPECT_TRUE(c.blocked);
  EXPECT_TRUE(c.valleys.empty());
  EXPECT_EQ(c.v_mps, 0.0);
  EXPECT_NEAR(c.omega_radps, st.params().blocked_turn_rate_radps, 1e-12);
  EXPECT_NEAR(c.heading_rad, 20.5 * kXi, 1e-12);
}

TEST(Steering, LimitsAreNeverExceeded) {
  // Random histograms, poses and goals; a stop (reached or blocked) may drop v to 0 at
  // once, every other command obeys |Δv| ≤ a·dt and |Δω| ≤ α·dt.
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Steering st;
  const SteeringParams& p = st.params();
  double v_prev = 0.0, w_prev = 0.0;
  Pose pose;
  for (int i = 0; i < 4000; ++i) {
    Eigen::VectorXd h(72);
    for (int k = 0; k < 72; ++k)
      h[k] = u(rng) < 0.3 ? 3.0 * p.threshold_high * u(rng) : 0.2 * p.threshold_low * u(rng);
    if (i % 97 == 0) h.setConstant(1e7);
    const double dt = 0.02 + 0.2 * u(rng);
    pose.yaw += (u(rng) - 0.5) * 0.5;
    pose.x += (u(rng) - 0.5) * 0.2;
    const SteeringCommand c = st.step(h, pose, 3.0 * std::cos(i * 0.01), 3.0 * std::sin(i * 0.013), dt);
    ASSERT_GE(c.v_mps, 0.0);
    ASSERT_LE(c.v_mps, p.max_speed_mps + 1e-15);
    ASSERT_LE(std::abs(c.omega_radps), p.max_turn_rate_radps + 1e-15);
    if (!c.reached) {
      ASSERT_LE(std::abs(c.omega_radps - w_prev), p.max_turn_accel_radps2 * dt + 1e-12) << i;
    }
    if (!c.reached && !c.blocked) {
      ASSERT_LE(std::abs(c.v_mps - v_prev), p.max_accel_mps2 * dt + 1e-12) << i;
    } else {
      ASSERT_EQ(c.v_mps, 0.0);
    }
    v_prev = c.v_mps;
    w_prev = c.omega_radps;
  }
}

TEST(Steering, InvalidParametersAndInputsAreRejected) {
  SteeringParams p;
  p.target_weight = 3.0;  // not > 2 + 2
  EXPECT_THROW(Steering{p}, std::invalid_argument);
  p = {};
  p.threshold_low = 2.0 * p.threshold_high;
  EXPECT_THROW(Steering{p}, std::invalid_argument);
  Steering st;
  EXPECT_THROW(st.step(Eigen::VectorXd::Zero(36), at(0, 0, 0), 1, 1, 0.1), std::invalid_argument);
  EXPECT_THROW(st.step(free_histogram(), at(0, 0, 0), 1, 1, 0.0), std::invalid_argument);
  Eigen::VectorXd h = free_histogram();
  h[3] = -1.0;
  EXPECT_THROW(st.step(h, at(0, 0, 0), 1, 1, 0.1), std::invalid_argument);
}

// --- the default thresholds against terrain (docs/steering.md) ------------------------

namespace {

// 63 × 63 grid of 80 mm around the RGC, with 3 mm noise; `height(x, y)` relative to the RGC.
template <class F>
Eigen::VectorXd histogram_of(F height, std::uint32_t seed = 1) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, 0.003);
  GridD e(63, 63);
  for (int r = 0; r < 63; ++r)
    for (int c = 0; c < 63; ++c) e(r, c) = height((c - 31) * 0.08, (r - 31) * 0.08) + noise(rng);
  PolarHistogramParams p;
  p.equalize_sectors = true;
  PolarHistogram ph(p);
  Eigen::VectorXd h(72);
  ph.compute(e, GridU8::Ones(63, 63), 0.08, h);
  return h;
}

}  // namespace

TEST(DefaultThresholds, FlatGroundAndATenDegreeRampAreFreeEverywhere) {
  const SteeringParams p;
  const Eigen::VectorXd flat = histogram_of([](double, double) { return 0.0; });
  EXPECT_LT(flat.maxCoeff(), 1e-2 * p.threshold_low);
  const Eigen::VectorXd ramp10 = histogram_of([](double x, double) { return std::tan(deg2rad(10)) * x; });
  EXPECT_LT(ramp10.maxCoeff(), p.threshold_low);
}

TEST(DefaultThresholds, ATwelveCentimetreCurbWithinTwoMetresBlocksTheWayToIt) {
  const SteeringParams p;
  for (double d : {1.0, 1.5, 2.0}) {
    const Eigen::VectorXd h = histogram_of([d](double x, double) { return x > d ? 0.12 : 0.0; });
    for (int k : {0, 1, 2, 70, 71})
      EXPECT_GT(h[k], 2.0 * p.threshold_high) << "curb at " << d << " m, sector " << k;
    EXPECT_LT(h[36], p.threshold_low);  // behind the robot: flat
  }
}

TEST(DefaultThresholds, AFifteenDegreeRampBlocksStraightUpButNotFortyFiveDegreesOff) {
  // Fall line along +y (90°): the sectors up and down the slope are blocked, those 45°
  // off it are free, so the robot can snake up (paper Fig. 8).
  const SteeringParams p;
  const Eigen::VectorXd h = histogram_of([](double, double y) { return std::tan(deg2rad(15)) * y; });
  EXPECT_GT(h[18], p.threshold_high);
  EXPECT_GT(h[54], p.threshold_high);
  EXPECT_LT(h[9], p.threshold_low);   // 45°
  EXPECT_LT(h[27], p.threshold_low);  // 135°
  // 40° and 50° off the fall line are free too (the legs of Fig. 8 may use either), while
  // 20° off it — a 14.1° grade, beyond the P3-DX's 14° — is blocked.
  EXPECT_LT(h[8], p.threshold_low);    // 40°: 50° off the fall line
  EXPECT_LT(h[10], p.threshold_low);   // 50°: 40° off
  EXPECT_GT(h[14], p.threshold_high);  // 70°: 20° off
  EXPECT_GT(h[22], p.threshold_high);  // 110°
}

TEST(DefaultThresholds, TheSpeedFallsToZeroAtAWindowFullOfTheRobotsGradeLimit) {
  // stop_pti is the PTI of a window full of a 14° slope head-on (TI 3.7·14 + noise).
  const SteeringParams p;
  const Eigen::VectorXd h = histogram_of([](double x, double) { return std::tan(deg2rad(14.0)) * x; });
  EXPECT_NEAR(h[0] / p.stop_pti, 1.0, 0.03);
}

TEST(Steering, TheCorridorCheckBlocksSectorsCapsTheSpeedAndHoldsBackATurnInPlace) {
  Steering s;
  ClearanceResult c;
  c.free_m.assign(72, 1.5);
  c.blocked.assign(72, 0);
  // The sectors straight ahead are blocked by the check (the PTI leaves them free).
  for (int k : {70, 71, 0, 1}) c.blocked[k] = 1;
  SteeringCommand cmd = s.step(free_histogram(), at(0, 0, 0), 10, 0, 0.0933, &c);
  EXPECT_EQ(cmd.clearance_sectors, 4);
  EXPECT_DOUBLE_EQ(cmd.v_mps, 0.0);  // its own yaw lies in a blocked sector
  // Free but short: the speed is held to √(2·a·d).
  Steering s2;
  ClearanceResult short_c = c;
  short_c.blocked.assign(72, 0);
  short_c.free_m.assign(72, 0.01);
  double v = 0.0;
  for (int i = 0; i < 40; ++i) v = s2.step(free_histogram(), at(0, 0, 0), 10, 0, 0.0933, &short_c).v_mps;
  EXPECT_LE(v, std::sqrt(2.0 * SteeringParams{}.max_accel_mps2 * 0.01) + 1e-12);
  EXPECT_GT(v, 0.0);
  // A goal behind the robot asks for a turn in place; an unseen circle holds it back.
  Steering s3;
  ClearanceResult no_pivot = short_c;
  no_pivot.free_m.assign(72, 1.5);
  no_pivot.pivot_free = false;
  cmd = s3.step(free_histogram(), at(0, 0, 0), -10, 0, 0.0933, &no_pivot);
  EXPECT_TRUE(cmd.pivot_blocked);
  EXPECT_DOUBLE_EQ(cmd.omega_radps, 0.0);
  EXPECT_DOUBLE_EQ(cmd.v_mps, 0.0);
  no_pivot.pivot_free = true;
  cmd = s3.step(free_histogram(), at(0, 0, 0), -10, 0, 0.0933, &no_pivot);
  EXPECT_FALSE(cmd.pivot_blocked);
  EXPECT_NE(cmd.omega_radps, 0.0);
}
