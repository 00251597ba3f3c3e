// EKF line segmentation (Eqs. 1–10, docs/scan-preprocessing.md): values derived by hand from the equations
// and scans built from the sensor geometry (Eq. 11).
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <vector>

#include "ptinav/scan_segmenter.hpp"
#include "ptinav/sensor_model.hpp"

using namespace ptinav;

namespace {

constexpr double kSigmaR = 0.010;  // default σ_r [m] (docs/scan-preprocessing.md)
constexpr double kSigmaQ = 0.005;  // default σ_q [m] (docs/scan-preprocessing.md)

// Ranges of the 151 central beams (β = −75° … +75°) of the tilted scanner on a flat floor
// at height floor_z in the body frame: each beam's ray intersected with the plane. The
// floor meets the scan plane in a straight line, so the returns are collinear (Eq. 1).
Eigen::VectorXd floor_scan(const Pose& pose, double floor_z) {
  const Eigen::Isometry3d t = transform_nb(pose) * transform_br(MountParams{});
  Eigen::VectorXd r(151);
  for (int k = 0; k < 151; ++k) {
    const double beta = deg2rad(k - 75);
    const Eigen::Vector3d u = t.linear() * Eigen::Vector3d(std::cos(beta), std::sin(beta), 0);
    r[k] = (floor_z - t.translation().z()) / u.z();
  }
  return r;
}

ScanMask all_valid(Eigen::Index n) { return ScanMask::Constant(n, true); }

Eigen::VectorXi segment(const Eigen::VectorXd& r, const ScanMask& valid, const SegmenterParams& p,
                        int* count = nullptr) {
  Eigen::VectorXi labels(r.size());
  const int c = segment_scan(r, valid, p, labels);
  if (count) *count = c;
  return labels;
}

Eigen::VectorXi labels_of(std::vector<int> v) {
  return Eigen::Map<Eigen::VectorXi>(v.data(), static_cast<Eigen::Index>(v.size()));
}

SegmenterParams sixty_degree_step() {
  SegmenterParams p;
  p.angular_step_rad = deg2rad(60.0);  // cos δ = 1/2: every number below is exact by hand
  return p;
}

}  // namespace

// Line at distance 1 m seen at bearings −60°, 0°, +60°: ranges 2, 1, 2 (Eq. 1 holds:
// 2·1 / (2·2·½ − 1) = 2). x̂(2|2) = (1, 2), D = 2·2·½ − 1 = 1, A = [[4, −1], [1, 0]].
TEST(ScanSegmenter, EkfPredictOnExactlyCollinearPointsGivesZeroInnovation) {
  RangeLineEkf ekf;
  ekf.initialise(2.0, 1.0, kSigmaR);
  EXPECT_DOUBLE_EQ(ekf.x1(), 1.0);
  EXPECT_DOUBLE_EQ(ekf.x2(), 2.0);
  ASSERT_TRUE(ekf.predict(0.5, kSigmaQ * kSigmaQ));
  EXPECT_DOUBLE_EQ(ekf.x1(), 2.0);
  EXPECT_DOUBLE_EQ(ekf.x2(), 1.0);
  EXPECT_DOUBLE_EQ(ekf.innovation(2.0), 0.0);
  // A·σ_r²I·Aᵀ = σ_r²·[[17, 4], [4, 1]], plus Q = σ_q²·I.
  EXPECT_NEAR(ekf.p11(), 17e-4 + 0.25e-4, 1e-15);
  EXPECT_NEAR(ekf.p12(), 4e-4, 1e-15);
  EXPECT_NEAR(ekf.p22(), 1e-4 + 0.25e-4, 1e-15);
  EXPECT_NEAR(ekf.innovation_variance(kSigmaR * kSigmaR), 18.25e-4, 1e-15);
}

TEST(ScanSegmenter, EkfPredictsTheNextRangeOfALineAtOneDegreeSteps) {
  // Line at 2.5 m from the scanner, normal at bearing 20°: l(β) = 2.5 / cos(β − 20°).
  auto l = [](double beta_deg) { return 2.5 / std::cos(deg2rad(beta_deg - 20.0)); };
  RangeLineEkf ekf;
  ekf.initialise(l(40), l(41), kSigmaR);
  for (int b = 42; b < 60; ++b) {
    ASSERT_TRUE(ekf.predict(std::cos(deg2rad(1.0)), kSigmaQ * kSigmaQ));
    EXPECT_NEAR(ekf.innovation(l(b)), 0.0, 1e-12) << "bearing " << b;
    ekf.update(ekf.innovation(l(b)), ekf.innovation_variance(kSigmaR * kSigmaR));
  }
}

// Eq. 10 with y = 0: x̂ unchanged; P(1,1) = p(1 − p/S) = p·σ_r²/S with p = 17.25e-4.
TEST(ScanSegmenter, EkfUpdateWithZeroInnovationOnlyShrinksTheCovariance) {
  RangeLineEkf ekf;
  ekf.initialise(2.0, 1.0, kSigmaR);
  ASSERT_TRUE(ekf.predict(0.5, kSigmaQ * kSigmaQ));
  const double s = ekf.innovation_variance(kSigmaR * kSigmaR);
  ekf.update(0.0, s);
  EXPECT_DOUBLE_EQ(ekf.x1(), 2.0);
  EXPECT_DOUBLE_EQ(ekf.x2(), 1.0);
  EXPECT_NEAR(ekf.p11(), 17.25e-4 * 1e-4 / 18.25e-4, 1e-15);
  EXPECT_NEAR(ekf.p12(), 4e-4 * 1e-4 / 18.25e-4, 1e-15);
  EXPECT_NEAR(ekf.p22(), 1.25e-4 - (4e-4 / 18.25e-4) * 4e-4, 1e-15);
}

TEST(ScanSegmenter, PredictionThatMissesTheNextBeamFailsAndKeepsTheState) {
  RangeLineEkf ekf;
  ekf.initialise(1.0, 2.0, kSigmaR);  // D = 2·1·½ − 2 = −1 < 0 at δ = 60°
  EXPECT_FALSE(ekf.predict(0.5, kSigmaQ * kSigmaQ));
  EXPECT_DOUBLE_EQ(ekf.x1(), 2.0);
  EXPECT_DOUBLE_EQ(ekf.p11(), 1e-4);
  ekf.initialise(1.0, 2.0, kSigmaR);  // D = 0 exactly: parallel to the beam, a break too
  EXPECT_FALSE(ekf.predict(1.0, 0.0));
}

// With S = 18.25e-4 m²: y = 0.08 m gives ζ = 3.507 ≤ 3.84, y = 0.09 m gives ζ = 4.438.
TEST(ScanSegmenter, GateAcceptsZetaBelowEpsilonAndBreaksAbove) {
  const SegmenterParams p = sixty_degree_step();
  int count = -1;
  Eigen::VectorXd r(3);
  r << 2.0, 1.0, 2.08;
  EXPECT_EQ(segment(r, all_valid(3), p, &count), labels_of({0, 0, 0}));
  EXPECT_EQ(count, 1);
  r << 2.0, 1.0, 2.09;
  EXPECT_EQ(segment(r, all_valid(3), p, &count), labels_of({-1, -1, -1}));
  EXPECT_EQ(count, 0);
  SegmenterParams wide = p;
  wide.gate = 4.5;  // ε above 4.438 lets the same return join
  EXPECT_EQ(segment(r, all_valid(3), wide), labels_of({0, 0, 0}));
}

TEST(ScanSegmenter, ExactFlatFloorSeenByTheTiltedScannerIsOneSegment) {
  const double floor_z = -0.0975;  // P3-DX axle height above the floor
  // Level, and rolled 2° with 3° nose down: the floor's line in the scan plane is then
  // oblique (ranges 1.97 … 18.2 m), still a line.
  for (const Pose& pose : {Pose{}, Pose{0, 0, 0, deg2rad(2), deg2rad(3), 0}}) {
    const Eigen::VectorXd r = floor_scan(pose, floor_z);
    int count = -1;
    EXPECT_EQ(segment(r, all_valid(151), SegmenterParams{}, &count), Eigen::VectorXi::Zero(151));
    EXPECT_EQ(count, 1);
  }
}

// A 95 % gate splits a line wherever noise puts ζ above ε, so a noisy line stays whole
// only while the noise is well inside σ_r; at σ_r/2 the 151 floor returns stay one
// segment (the same holds for other seeds; see docs/scan-preprocessing.md).
TEST(ScanSegmenter, FlatFloorWithHalfSigmaNoiseStaysOneSegment) {
  const Eigen::VectorXd exact = floor_scan(Pose{}, -0.0975);
  std::mt19937 rng(20240601);
  std::normal_distribution<double> noise(0.0, kSigmaR / 2.0);
  for (int scan = 0; scan < 20; ++scan) {
    Eigen::VectorXd r = exact;
    for (Eigen::Index k = 0; k < r.size(); ++k) r[k] += noise(rng);
    int count = -1;
    EXPECT_EQ(segment(r, all_valid(151), SegmenterParams{}, &count), Eigen::VectorXi::Zero(151))
        << "scan " << scan;
    EXPECT_EQ(count, 1);
  }
}

TEST(ScanSegmenter, FifteenCentimetreRangeStepSplitsTheScan) {
  // Floor for beams 0–74, then floor 3 cm lower (a step down): at β = 0 the range grows by
  // 0.03 m / sin 10° = 0.173 m. The return at the step starts the second process, which
  // then follows the new line.
  Eigen::VectorXd r = floor_scan(Pose{}, -0.0975);
  r.tail(76) = floor_scan(Pose{}, -0.1275).tail(76);
  ASSERT_NEAR(r[75] - r[74], 0.03 / std::sin(deg2rad(10)), 1e-3);
  int count = -1;
  const Eigen::VectorXi labels = segment(r, all_valid(151), SegmenterParams{}, &count);
  EXPECT_EQ(count, 2);
  for (int k = 0; k < 151; ++k) EXPECT_EQ(labels[k], k < 75 ? 0 : 1) << "beam " << k;
}

TEST(ScanSegmenter, ReturnThatBreaksTheLineStartsTheNextProcess) {
  // Front surface (beams 0–9), one mixed pixel halfway to the background (beam 10), the
  // background 1 m behind (a line at 3 m, beams 11–20). Beam 10 starts a process that
  // beam 11 initialises; beam 12 misses the line through 10 and 11 and starts the next
  // one. So 10 and 11 form a two-return process: both isolated.
  Eigen::VectorXd r(21);
  for (int k = 0; k < 21; ++k) r[k] = 2.0 / std::cos(deg2rad(k - 10));
  r[10] += 0.5;
  for (int k = 11; k < 21; ++k) r[k] = 3.0 / std::cos(deg2rad(k - 10));
  int count = -1;
  EXPECT_EQ(segment(r, all_valid(21), SegmenterParams{}, &count),
            labels_of({0, 0, 0, 0, 0, 0, 0, 0, 0, 0, -1, -1, 1, 1, 1, 1, 1, 1, 1, 1, 1}));
  EXPECT_EQ(count, 2);
}

TEST(ScanSegmenter, InvalidReturnsBreakSegmentsAndAreLabelledMinusTwo) {
  Eigen::VectorXd r(10);
  for (int k = 0; k < 10; ++k) r[k] = 3.0 / std::cos(deg2rad(k));
  ScanMask valid = all_valid(10);
  valid[4] = false;
  EXPECT_EQ(segment(r, valid, SegmenterParams{}), labels_of({0, 0, 0, 0, -2, 1, 1, 1, 1, 1}));
}

TEST(ScanSegmenter, NonFiniteAndNonPositiveRangesAreInvalid) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  Eigen::VectorXd r(12);
  for (int k = 0; k < 12; ++k) r[k] = 3.0;
  r[0] = nan;
  r[4] = inf;
  r[5] = 0.0;
  r[6] = -1.0;
  r[11] = -inf;
  int count = -1;
  // 1–3 is one process (3 returns); 7–10 another; constant ranges are a near-line at 1°.
  EXPECT_EQ(segment(r, all_valid(12), SegmenterParams{}, &count),
            labels_of({-2, 0, 0, 0, -2, -2, -2, 1, 1, 1, 1, -2}));
  EXPECT_EQ(count, 2);
}

TEST(ScanSegmenter, ProcessesShorterThanThreeReturnsAreIsolated) {
  Eigen::VectorXd r(9);
  for (int k = 0; k < 9; ++k) r[k] = 3.0;
  ScanMask valid = all_valid(9);
  valid[1] = false;  // process {0}: one return
  valid[4] = false;  // process {2, 3}: two returns; process {5, …, 8}: a segment
  EXPECT_EQ(segment(r, valid, SegmenterParams{}), labels_of({-1, -2, -1, -1, -2, 0, 0, 0, 0}));
  SegmenterParams five;
  five.min_segment_points = 5;
  EXPECT_EQ(segment(r, valid, five), labels_of({-1, -2, -1, -1, -2, -1, -1, -1, -1}));
}

TEST(ScanSegmenter, EmptyScanHasNoSegments) {
  Eigen::VectorXd r(0);
  int count = -1;
  EXPECT_EQ(segment(r, all_valid(0), SegmenterParams{}, &count).size(), 0);
  EXPECT_EQ(count, 0);
}

TEST(ScanSegmenter, ParametersOutOfTheirDomainAreRejected) {
  auto rejects = [](void (*edit)(SegmenterParams&)) {
    SegmenterParams p;
    edit(p);
    EXPECT_THROW(validate(p), std::invalid_argument);
  };
  rejects([](SegmenterParams& p) { p.angular_step_rad = 0.0; });
  rejects([](SegmenterParams& p) { p.angular_step_rad = kPi / 2; });
  rejects([](SegmenterParams& p) { p.range_sigma_m = 0.0; });
  rejects([](SegmenterParams& p) { p.process_sigma_m = -0.001; });
  rejects([](SegmenterParams& p) { p.gate = 0.0; });
  rejects([](SegmenterParams& p) { p.gate = std::numeric_limits<double>::quiet_NaN(); });
  rejects([](SegmenterParams& p) { p.min_segment_points = 2; });
  EXPECT_NO_THROW(validate(SegmenterParams{}));
}

TEST(ScanSegmenter, MismatchedLengthsAreRejected) {
  Eigen::VectorXd r = Eigen::VectorXd::Constant(5, 1.0);
  Eigen::VectorXi labels(4);
  EXPECT_THROW(segment_scan(r, all_valid(5), SegmenterParams{}, labels), std::invalid_argument);
  Eigen::VectorXi ok(5);
  EXPECT_THROW(segment_scan(r, all_valid(4), SegmenterParams{}, ok), std::invalid_argument);
}
