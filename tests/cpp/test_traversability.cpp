// Traversability (paper §5, Eqs. 15–16): plane fits, closed-form TIs on ramps,
// unknown patches, grid edges, and the batch fitter against a direct per-patch fit.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "ptinav/frames.hpp"
#include "ptinav/traversability.hpp"

using namespace ptinav;

namespace {

constexpr double kCell = 0.08;

// A plane rising with slope `slope_rad` along the fall-line direction `gamma_rad`:
// h = tan(s)·(x cos γ + y sin γ) + offset, x = c·cell, y = r·cell (docs/conventions.md).
GridD ramp(int rows, int cols, double slope_rad, double gamma_rad, double offset = 0.3) {
  GridD e(rows, cols);
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < cols; ++c) {
      e(r, c) =
          offset + std::tan(slope_rad) * (c * kCell * std::cos(gamma_rad) + r * kCell * std::sin(gamma_rad));
    }
  }
  return e;
}

GridU8 all_seen(int rows, int cols) { return GridU8::Ones(rows, cols); }

// Closed form of max(|φ|, |θ|) on such a plane at heading ψ, Δ = ψ − γ (derivation in
// docs/traversability.md): n = (−sin s cos γ, −sin s sin γ, cos s), so n·f = −sin s cos Δ,
// n·l = sin s sin Δ, hence sin φ = −sin s·sin Δ and tan θ = −tan s·cos Δ.
double ramp_slope_deg(double slope_rad, double delta_rad) {
  const double roll = std::asin(std::sin(slope_rad) * std::abs(std::sin(delta_rad)));
  const double pitch = std::atan(std::tan(slope_rad) * std::abs(std::cos(delta_rad)));
  return rad2deg(std::max(roll, pitch));
}

// The patch of centre (r, c) as points, for a direct fit.
Points3 patch_points(const GridD& e, const GridU8& s, int r, int c, int L) {
  std::vector<Eigen::Vector3d> pts;
  for (int rr = r - L; rr <= r + L; ++rr) {
    for (int cc = c - L; cc <= c + L; ++cc) {
      if (s(rr, cc)) pts.emplace_back(cc * kCell, rr * kCell, e(rr, cc));
    }
  }
  Points3 p(pts.size(), 3);
  for (std::size_t i = 0; i < pts.size(); ++i) p.row(i) = pts[i].transpose();
  return p;
}

}  // namespace

TEST(FitPlane, ExactTiltedPlaneHasItsNormalAndNoResidual) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-2.0, 2.0);
  for (const auto& [a, b] :
       {std::pair{0.0, 0.0}, std::pair{0.3, -0.1}, std::pair{2.0, 1.5}, std::pair{-4.0, 0.2}}) {
    Points3 p(40, 3);
    for (int i = 0; i < 40; ++i) {
      const double x = u(rng), y = u(rng);
      p.row(i) << x, y, 1.25 + a * x + b * y;
    }
    const PlaneFit fit = fit_plane(p);
    const Eigen::Vector3d expected = Eigen::Vector3d(-a, -b, 1.0).normalized();
    EXPECT_NEAR((fit.normal - expected).norm(), 0.0, 1e-12) << "a=" << a << " b=" << b;
    // s3 of an exact plane is zero up to rounding (≈ ε·s1), so s3² is far below ε·s1².
    const double s1_sq = (p.rowwise() - p.colwise().mean()).squaredNorm();
    EXPECT_LE(fit.residual_m2, 1e-24 * s1_sq);
    EXPECT_EQ(fit.count, 40);
  }
}

TEST(FitPlane, VerticalPlaneIsOrientedByTheTieRule) {
  // Points on x = 1: normal ±x; with n_z = 0 and n_y = 0 the rule picks n_x ≥ 0.
  Points3 p(5, 3);
  p << 1, 0, 0, 1, 1, 0, 1, 0, 1, 1, 2, 3, 1, -1, 2;
  const PlaneFit fit = fit_plane(p);
  EXPECT_NEAR(fit.normal.x(), 1.0, 1e-12);
  EXPECT_NEAR(fit.residual_m2, 0.0, 1e-24);
}

TEST(FitPlane, SaddleOfFourPointsHasTheHandDerivedResidual) {
  // Heights +d, −d, +d, −d on the corners of a unit square (a checkerboard): the pattern is
  // orthogonal to every linear function, so the TLS plane is z = 0 and s3² = 4·d².
  const double d = 0.01;
  Points3 p(4, 3);
  p << 0, 0, d, 1, 0, -d, 1, 1, d, 0, 1, -d;
  const PlaneFit fit = fit_plane(p);
  EXPECT_NEAR(fit.residual_m2, 4 * d * d, 1e-16);
  EXPECT_NEAR(fit.normal.z(), 1.0, 1e-12);
}

TEST(FitPlane, RejectsFewerThanThreePointsAndNonFiniteInput) {
  Points3 two(2, 3);
  two.setZero();
  EXPECT_THROW(fit_plane(two), std::invalid_argument);
  Points3 bad(3, 3);
  bad << 0, 0, 0, 1, 0, 0, 0, 1, std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(fit_plane(bad), std::invalid_argument);
}

TEST(SmallestEigenpair, FindsTheSmallestOfADiagonalMatrix) {
  const SmallestEigenpair ep = smallest_eigenpair(Eigen::Vector3d(3.0, 0.5, 2.0).asDiagonal());
  EXPECT_NEAR(ep.value, 0.5, 1e-15);
  EXPECT_NEAR(std::abs(ep.vector.y()), 1.0, 1e-15);
}

TEST(SmallestEigenpair, NearlyDoubleSmallestEigenvalueStillGivesAnEigenpair) {
  // λ = 1 and 1 + 1e-13 in a rotated basis: any unit vector of their plane is right to
  // within rounding; the result must satisfy M·v ≈ λ·v and lie in that plane.
  const Eigen::Matrix3d q = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  const Eigen::Matrix3d m = q * Eigen::Vector3d(1.0, 1.0 + 1e-13, 5.0).asDiagonal() * q.transpose();
  const SmallestEigenpair ep = smallest_eigenpair(m);
  EXPECT_NEAR(ep.value, 1.0, 1e-12);
  EXPECT_NEAR((m * ep.vector - ep.value * ep.vector).norm(), 0.0, 1e-12);
  EXPECT_NEAR(std::abs(ep.vector.dot(q.col(2))), 0.0, 1e-9);
  EXPECT_NEAR(ep.vector.norm(), 1.0, 1e-15);
}

TEST(RollPitch, FollowRep103SignsOnARampRisingAlongX) {
  const double s = deg2rad(12);
  const Eigen::Vector3d n(-std::sin(s), 0.0, std::cos(s));
  // Facing uphill (+x): nose up is negative pitch; no roll.
  RollPitch rp = roll_pitch_on_plane(n, 0.0);
  EXPECT_NEAR(rp.pitch_rad, -s, 1e-15);
  EXPECT_NEAR(rp.roll_rad, 0.0, 1e-15);
  // Facing +y: the right side (+x) is uphill, so the left side is down: negative roll.
  rp = roll_pitch_on_plane(n, kPi / 2);
  EXPECT_NEAR(rp.roll_rad, -s, 1e-15);
  EXPECT_NEAR(rp.pitch_rad, 0.0, 1e-15);
}

TEST(Traversability, RampMatchesTheClosedFormAt0And40And90DegreesOffTheFallLine) {
  const double s = deg2rad(15), gamma = deg2rad(30);
  const GridD e = ramp(15, 15, s, gamma);
  const GridU8 seen = all_seen(15, 15);
  TraversabilityParams p;
  GridD out(15, 15);
  for (double delta_deg : {0.0, 40.0, 90.0}) {
    const double psi = gamma + deg2rad(delta_deg);
    traversability(e, seen, kCell, psi, p, out);
    const double expected = p.f1 * ramp_slope_deg(s, deg2rad(delta_deg));  // exact plane: σ = 0
    EXPECT_NEAR(out(7, 7), expected, 1e-9 * expected) << "Δ = " << delta_deg;
    EXPECT_NEAR(out(5, 9), expected, 1e-9 * expected) << "Δ = " << delta_deg;
  }
  // The numbers themselves, by hand: Δ = 0 and 90° give the slope (15°), Δ = 40° gives
  // atan(tan 15°·cos 40°) = atan(0.205261) = 11.5995° (pitch beats the roll
  // asin(sin 15°·sin 40°) = asin(0.166366) = 9.5764°).
  EXPECT_NEAR(ramp_slope_deg(s, 0.0), 15.0, 1e-12);
  EXPECT_NEAR(ramp_slope_deg(s, deg2rad(90)), 15.0, 1e-12);
  EXPECT_NEAR(ramp_slope_deg(s, deg2rad(40)), 11.5995, 1e-4);

  p.conventional = true;
  for (double delta_deg : {0.0, 40.0, 90.0}) {
    traversability(e, seen, kCell, gamma + deg2rad(delta_deg), p, out);
    EXPECT_NEAR(out(7, 7), p.f1 * 15.0, 1e-9 * p.f1 * 15.0) << "conventional, Δ = " << delta_deg;
  }
}

TEST(Traversability, RoughnessTermUsesMillimetresAndTheSeenCount) {
  // A checkerboard of ±d over a 9×9 patch: its column and row sums alternate in sign
  // symmetrically about the centre, so Σu·h = Σv·h = 0 and the TLS plane is level.
  const int n = 9;
  const double d = 0.004;
  GridD e(n, n);
  for (int r = 0; r < n; ++r)
    for (int c = 0; c < n; ++c) e(r, c) = ((r + c) % 2 == 0) ? d : -d;
  const GridU8 seen = all_seen(n, n);
  // The direct fit gives σ; the TI must be F1·slope + F2·σ[mm²]/81.
  const PlaneFit fit = fit_plane(patch_points(e, seen, 4, 4, 4));
  TraversabilityParams p;
  GridD out(n, n);
  traversability(e, seen, kCell, 0.3, p, out);
  const double expected =
      p.f1 * slope_deg(fit.normal, std::cos(0.3), std::sin(0.3), false) + p.f2 * fit.residual_m2 * 1e6 / 81.0;
  EXPECT_NEAR(out(4, 4), expected, 1e-9 * expected);
  // By hand: 41 cells at +d and 40 at −d, mean d/81, σ = 81·d² − d²/81, σ/N ≈ d² = 16 mm².
  EXPECT_NEAR(fit.residual_m2 * 1e6 / 81.0, 16.0, 0.01);
}

TEST(Traversability, PatchWithTooFewSeenCellsIsUnknown) {
  const GridD e = ramp(9, 9, deg2rad(5), 0.0);
  TraversabilityParams p;
  ASSERT_EQ(min_seen_cells(p), 49);  // ceil(0.6·81)
  GridU8 seen = GridU8::Zero(9, 9);
  int k = 0;
  for (int r = 0; r < 9 && k < 48; ++r)
    for (int c = 0; c < 9 && k < 48; ++c, ++k) seen(r, c) = 1;
  GridD out(9, 9);
  traversability(e, seen, kCell, 0.0, p, out);
  EXPECT_TRUE(std::isnan(out(4, 4))) << "48 seen cells";
  seen(8, 8) = 1;  // 49
  traversability(e, seen, kCell, 0.0, p, out);
  EXPECT_NEAR(out(4, 4), p.f1 * 5.0, 1e-9);
}

TEST(Traversability, CellsWhosePatchLeavesTheGridAreNaN) {
  const GridD e = ramp(12, 14, deg2rad(3), 1.0);
  GridD out(12, 14);
  traversability(e, all_seen(12, 14), kCell, 0.2, TraversabilityParams{}, out);
  for (int r = 0; r < 12; ++r) {
    for (int c = 0; c < 14; ++c) {
      const bool inside = r >= 4 && r < 8 && c >= 4 && c < 10;
      EXPECT_EQ(std::isnan(out(r, c)), !inside) << r << "," << c;
    }
  }
}

TEST(Traversability, UnseenCellsMayHoldNaNAndAreIgnored) {
  GridD e = ramp(11, 11, deg2rad(8), 0.5);
  GridU8 seen = all_seen(11, 11);
  e(3, 6) = std::numeric_limits<double>::quiet_NaN();
  seen(3, 6) = 0;
  GridD out(11, 11);
  traversability(e, seen, kCell, 0.5, TraversabilityParams{}, out);
  EXPECT_NEAR(out(5, 5), 3.7 * 8.0, 1e-9);
  seen(3, 6) = 1;  // now a seen NaN: an error, not a silent NaN
  EXPECT_THROW(traversability(e, seen, kCell, 0.5, TraversabilityParams{}, out), std::invalid_argument);
}

TEST(PatchFitter, BatchFitsEqualDirectFitsOnRoughSparseTerrain) {
  // Random rough terrain with steps and holes: every patch from the separable moments
  // must equal an independent two-pass fit of its points (1e-9 relative on the TI).
  std::mt19937 rng(11);
  std::normal_distribution<double> noise(0.0, 0.02);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const int rows = 30, cols = 37;
  for (double fill : {0.97, 0.7}) {
    GridD e(rows, cols);
    GridU8 seen(rows, cols);
    for (int r = 0; r < rows; ++r) {
      for (int c = 0; c < cols; ++c) {
        e(r, c) = 0.4 + 0.02 * c + 0.01 * r + noise(rng) + (c > 20 ? 0.12 : 0.0) + (r > 22 ? -0.1 : 0.0);
        seen(r, c) = u(rng) < fill;
      }
    }
    TraversabilityParams p;
    PatchFitter fitter(p.patch_half_size);
    fitter.fit(e, seen, kCell, 0, 0, rows, cols, min_seen_cells(p));
    int compared = 0;
    for (int r = 4; r < rows - 4; ++r) {
      for (int c = 4; c < cols - 4; ++c) {
        const PlaneFit batch = fitter.plane(r, c);
        const Points3 pts = patch_points(e, seen, r, c, 4);
        ASSERT_EQ(batch.count, pts.rows());
        if (batch.count < min_seen_cells(p)) {
          EXPECT_TRUE(std::isnan(batch.normal.x()));
          continue;
        }
        const PlaneFit direct = fit_plane(pts);
        for (double yaw : {0.0, 1.1, 2.5}) {
          const double a = traversability_index(batch, yaw, p), b = traversability_index(direct, yaw, p);
          EXPECT_NEAR(a, b, 1e-9 * std::abs(b) + 1e-12) << r << "," << c;
        }
        EXPECT_NEAR(batch.residual_m2, direct.residual_m2, 1e-9 * direct.residual_m2 + 1e-18);
        ++compared;
      }
    }
    EXPECT_GT(compared, 100);
  }
}

TEST(PatchFitter, SubRectangleAndReuseGiveTheSameFits) {
  const GridD e = ramp(25, 25, deg2rad(6), 2.0);
  GridU8 seen = all_seen(25, 25);
  seen(10, 10) = 0;
  PatchFitter fitter(4);
  fitter.fit(e, seen, kCell, 0, 0, 25, 25, 49);
  const PlaneFit whole = fitter.plane(6, 6);
  fitter.fit(e, seen, kCell, 2, 3, 7, 5, 49);  // a smaller rectangle: reuses the buffers
  EXPECT_EQ(fitter.rows(), 7);
  EXPECT_EQ(fitter.cols(), 5);
  const PlaneFit part = fitter.plane(6 - 2, 6 - 3);
  EXPECT_NEAR((whole.normal - part.normal).norm(), 0.0, 1e-14);
  EXPECT_EQ(whole.count, 80);
  EXPECT_EQ(fitter.count()[0], -1);  // centre (2, 3): its patch leaves the grid
}

TEST(SlopeDeg, PicksTheLargerOfRollAndPitch) {
  // A plane tilted about both axes, checked against asin/atan2 of docs/traversability.md directly.
  const Eigen::Vector3d n = Eigen::Vector3d(0.3, -0.2, 0.9).normalized();
  for (double yaw = 0.0; yaw < kTwoPi; yaw += 0.37) {
    const RollPitch rp = roll_pitch_on_plane(n, yaw);
    const double expected = rad2deg(std::max(std::abs(rp.roll_rad), std::abs(rp.pitch_rad)));
    EXPECT_NEAR(slope_deg(n, std::cos(yaw), std::sin(yaw), false), expected, 1e-12 * expected) << yaw;
  }
  EXPECT_NEAR(slope_deg(n, 1.0, 0.0, true), rad2deg(std::acos(n.z())), 1e-12);
  EXPECT_NEAR(slope_deg(Eigen::Vector3d::UnitZ(), 1.0, 0.0, false), 0.0, 0.0);
  EXPECT_NEAR(slope_deg(Eigen::Vector3d::UnitX(), 1.0, 0.0, false), 90.0, 1e-12);
}

TEST(TraversabilityParams, InvalidValuesAreRejected) {
  TraversabilityParams p;
  p.patch_half_size = 0;
  EXPECT_THROW(validate(p), std::invalid_argument);
  p = {};
  p.min_seen_fraction = 1.5;
  EXPECT_THROW(validate(p), std::invalid_argument);
  p = {};
  p.f1 = -1.0;
  EXPECT_THROW(validate(p), std::invalid_argument);
}
