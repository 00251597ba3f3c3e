// PTI histogram (paper §6, Eqs. 17–20): sectors, magnitudes, unknown cells, the
// polar evaluation of each cell's TI, and the window decision.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "ptinav/frames.hpp"
#include "ptinav/polar_histogram.hpp"

using namespace ptinav;

namespace {

constexpr double kCell = 0.08;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

GridD ramp(int n, double slope_rad, double gamma_rad) {
  GridD e(n, n);
  for (int r = 0; r < n; ++r)
    for (int c = 0; c < n; ++c)
      e(r, c) = 0.2 + std::tan(slope_rad) * kCell * (c * std::cos(gamma_rad) + r * std::sin(gamma_rad));
  return e;
}

// max(|φ|, |θ|) on a plane of slope s at heading Δ off its fall line (docs/traversability.md).
double ramp_slope_deg(double s, double delta) {
  return rad2deg(std::max(std::asin(std::sin(s) * std::abs(std::sin(delta))),
                          std::atan(std::tan(s) * std::abs(std::cos(delta)))));
}

// W_k = Σ (d_max − d) [cells] over the window cells of sector k, from the tables.
Eigen::VectorXd sector_weights(const PolarHistogram& ph) {
  Eigen::VectorXd w = Eigen::VectorXd::Zero(ph.params().sectors);
  const auto& st = ph.sector_table();
  for (int r = 0; r < st.rows(); ++r)
    for (int c = 0; c < st.cols(); ++c)
      if (st(r, c) >= 0) w[st(r, c)] += ph.weight_table_cells()(r, c);
  return w;
}

}  // namespace

TEST(SectorOfOffset, AxesAndDiagonalsOpenTheirSectors) {
  EXPECT_EQ(sector_of_offset(1, 0, 72), 0);
  EXPECT_EQ(sector_of_offset(3, 3, 72), 9);     // 45° exactly
  EXPECT_EQ(sector_of_offset(0, 2, 72), 18);    // 90°
  EXPECT_EQ(sector_of_offset(-1, 1, 72), 27);   // 135°
  EXPECT_EQ(sector_of_offset(-5, 0, 72), 36);   // 180°
  EXPECT_EQ(sector_of_offset(0, -1, 72), 54);   // 270°
  EXPECT_EQ(sector_of_offset(7, -7, 72), 63);   // 315°
  EXPECT_EQ(sector_of_offset(10, 1, 72), 1);    // atan(0.1) = 5.71°
  EXPECT_EQ(sector_of_offset(27, -1, 72), 71);  // 357.9°
  EXPECT_EQ(sector_of_offset(1, 0, 4), 0);
  EXPECT_EQ(sector_of_offset(0, 1, 4), 1);
}

TEST(SectorOfOffset, NoOtherCellOfTheWindowLiesNearASectorBorder) {
  // The 1e-9-sector guard may only move bearings that are exactly on a border; every
  // other offset of a 55-cell window must be far from one.
  double closest = 1.0;
  for (int dy = -27; dy <= 27; ++dy) {
    for (int dx = -27; dx <= 27; ++dx) {
      if ((dx == 0 && dy == 0) || dx == 0 || dy == 0 || std::abs(dx) == std::abs(dy)) continue;
      double eps = std::atan2(dy, dx);
      if (eps < 0) eps += kTwoPi;
      const double x = eps / deg2rad(5.0);
      closest = std::min(closest, std::abs(x - std::round(x)));
    }
  }
  EXPECT_GT(closest, 1e-4);
}

TEST(PolarHistogram, OneObstacleCellLandsInItsSectorWithTauSquaredTimesDmaxMinusD) {
  PolarHistogram ph;
  GridD ti = GridD::Zero(55, 55);
  // Offset (dx, dy) = (5, 3): bearing atan2(3, 5) = 30.96°, sector 6.
  ti(27 + 3, 27 + 5) = 2.0;
  Eigen::VectorXd h(72);
  ph.accumulate(ti, kCell, h);
  const double dmax = 27.0 * std::sqrt(2.0) * kCell, d = std::sqrt(34.0) * kCell;
  for (int k = 0; k < 72; ++k) {
    EXPECT_NEAR(h[k], k == 6 ? 4.0 * (dmax - d) : 0.0, 1e-12) << k;
  }
  // A corner cell of S* has d = d_max, so it adds nothing whatever its TI (Eq. 18).
  ti.setZero();
  ti(0, 54) = 1000.0;
  ph.accumulate(ti, kCell, h);
  EXPECT_NEAR(h.cwiseAbs().maxCoeff(), 0.0, 1e-9);
}

TEST(PolarHistogram, TheRgcItselfIsExcluded) {
  PolarHistogram ph;
  GridD ti = GridD::Zero(55, 55);
  ti(27, 27) = 1.0e6;
  Eigen::VectorXd h(72);
  ph.accumulate(ti, kCell, h);
  EXPECT_EQ(h.cwiseAbs().maxCoeff(), 0.0);
}

TEST(PolarHistogram, UnknownCellsCountAsUnknownTi) {
  PolarHistogramParams p;
  p.unknown_ti = 3.0;
  PolarHistogram ph(p);
  const GridD ti = GridD::Constant(55, 55, kNaN);
  Eigen::VectorXd h(72);
  ph.accumulate(ti, kCell, h);
  // Σ_k h_k = 9·cs·Σ (d_max − d), the sum taken here directly over the window cells
  // other than the RGC.
  double total = 0.0;
  for (int dy = -27; dy <= 27; ++dy)
    for (int dx = -27; dx <= 27; ++dx)
      if (dx != 0 || dy != 0) total += 27.0 * std::sqrt(2.0) - std::hypot(dx, dy);
  EXPECT_NEAR(h.sum(), 9.0 * kCell * total, 1e-9 * h.sum());
  p.unknown_ti = 0.0;  // the default: unknown cells add nothing
  PolarHistogram ph0(p);
  ph0.accumulate(ti, kCell, h);
  EXPECT_EQ(h.cwiseAbs().maxCoeff(), 0.0);
}

TEST(PolarHistogram, EachSectorOfARampReadsItsOwnHeadingsTi) {
  // On an exact plane every cell of sector k has the same TI, the one for heading
  // ρ_k = k·5°: h_k = τ_k²·W_k·cs with τ_k = F1·max(|φ|, |θ|) at Δ = ρ_k − γ.
  const double s = deg2rad(14), gamma = deg2rad(70);
  PolarHistogram ph;
  const GridD e = ramp(63, s, gamma);
  Eigen::VectorXd h(72);
  ph.compute(e, GridU8::Ones(63, 63), kCell, h);
  const Eigen::VectorXd w = sector_weights(ph);
  for (int k = 0; k < 72; ++k) {
    const double tau = 3.7 * ramp_slope_deg(s, deg2rad(5.0 * k) - gamma);
    EXPECT_NEAR(h[k], tau * tau * w[k] * kCell, 1e-9 * h[k]) << k;
  }
  // Along the fall line the full slope counts, 45° off it much less (snaking, Fig. 8).
  EXPECT_NEAR(ramp_slope_deg(s, 0.0), 14.0, 1e-12);
  EXPECT_LT(ramp_slope_deg(s, deg2rad(45)), 10.0);
}

TEST(PolarHistogram, ConventionalTiIsTheSameSlopeInEverySector) {
  const double s = deg2rad(14);
  TraversabilityParams tp;
  tp.conventional = true;
  PolarHistogram ph(PolarHistogramParams{}, tp);
  Eigen::VectorXd h(72);
  ph.compute(ramp(63, s, deg2rad(70)), GridU8::Ones(63, 63), kCell, h);
  const Eigen::VectorXd w = sector_weights(ph);
  const double tau = 3.7 * 14.0;
  for (int k = 0; k < 72; ++k) EXPECT_NEAR(h[k], tau * tau * w[k] * kCell, 1e-9 * h[k]) << k;
}

TEST(PolarHistogram, FlatGroundGivesAnEmptyHistogram) {
  PolarHistogram ph;
  Eigen::VectorXd h(72);
  ph.compute(GridD::Constant(63, 63, 0.7), GridU8::Ones(63, 63), kCell, h);
  EXPECT_LT(h.cwiseAbs().maxCoeff(), 1e-18);
}

TEST(PolarHistogram, WindowIsTheCentralCellsAndTheOuterRingOnlyServesPatches) {
  // A grid of side ws + 2L: every window cell has a complete patch (no unknown TI).
  // A grid of side ws: the outer L rings of the window have no patch and add nothing.
  const double s = deg2rad(9), gamma = deg2rad(200);
  PolarHistogram ph;
  Eigen::VectorXd h_full(72), h_small(72);
  ph.compute(ramp(63, s, gamma), GridU8::Ones(63, 63), kCell, h_full);
  EXPECT_FALSE(ph.window_ti().block(0, 0, 27, 27).array().isNaN().any());
  ph.compute(ramp(55, s, gamma), GridU8::Ones(55, 55), kCell, h_small);
  Eigen::VectorXd w_inner = Eigen::VectorXd::Zero(72);
  for (int r = 4; r < 51; ++r)
    for (int c = 4; c < 51; ++c)
      if (ph.sector_table()(r, c) >= 0) w_inner[ph.sector_table()(r, c)] += ph.weight_table_cells()(r, c);
  for (int k = 0; k < 72; ++k) {
    const double tau = 3.7 * ramp_slope_deg(s, deg2rad(5.0 * k) - gamma);
    EXPECT_NEAR(h_small[k], tau * tau * w_inner[k] * kCell, 1e-9 * h_small[k] + 1e-12) << k;
  }
  EXPECT_TRUE(std::isnan(ph.window_ti()(0, 0)));
  EXPECT_TRUE(std::isnan(ph.window_ti()(27, 27)));  // the RGC
}

TEST(PolarHistogram, RejectsGridsItCannotCentre) {
  PolarHistogram ph;
  Eigen::VectorXd h(72);
  EXPECT_THROW(ph.compute(GridD::Zero(53, 53), GridU8::Ones(53, 53), kCell, h), std::invalid_argument);
  EXPECT_THROW(ph.compute(GridD::Zero(64, 64), GridU8::Ones(64, 64), kCell, h), std::invalid_argument);
  EXPECT_THROW(ph.compute(GridD::Zero(63, 65), GridU8::Ones(63, 65), kCell, h), std::invalid_argument);
  Eigen::VectorXd h_short(36);
  EXPECT_THROW(ph.compute(GridD::Zero(63, 63), GridU8::Ones(63, 63), kCell, h_short), std::invalid_argument);
  PolarHistogramParams even;
  even.window_size = 54;
  EXPECT_THROW(PolarHistogram{even}, std::invalid_argument);
}

TEST(PolarHistogram, EqualizedSectorsReadTheSameForUniformTi) {
  // Without equalising, a uniform TI reads up to ~3× more in a sector holding an axis or
  // a diagonal than in its neighbour; with it every sector reads τ²·W̄·cs.
  PolarHistogramParams p;
  PolarHistogram raw(p);
  p.equalize_sectors = true;
  PolarHistogram eq(p);
  const GridD ti = GridD::Constant(55, 55, 2.0);
  Eigen::VectorXd h_raw(72), h_eq(72);
  raw.accumulate(ti, kCell, h_raw);
  eq.accumulate(ti, kCell, h_eq);
  EXPECT_GT(h_raw.maxCoeff() / h_raw.minCoeff(), 2.5);
  const double mean = sector_weights(raw).mean();
  for (int k = 0; k < 72; ++k) EXPECT_NEAR(h_eq[k], 4.0 * mean * kCell, 1e-9 * h_eq[k]) << k;
  EXPECT_NEAR(h_eq.sum(), h_raw.sum(), 1e-9 * h_raw.sum());
}

TEST(PolarHistogram, ComputeAgreesWithAccumulateOfItsOwnWindowTi) {
  GridD e = ramp(63, deg2rad(4), 1.0);
  GridU8 seen = GridU8::Ones(63, 63);
  for (int r = 30; r < 40; ++r)
    for (int c = 35; c < 63; ++c) e(r, c) += 0.12;        // a step
  for (int r = 0; r < 63; r += 3) seen.row(r).setZero();  // every third row unseen
  PolarHistogramParams p;
  p.unknown_ti = 0.5;
  PolarHistogram ph(p);
  Eigen::VectorXd h(72), h2(72);
  ph.compute(e, seen, kCell, h);
  ph.accumulate(ph.window_ti(), kCell, h2);
  for (int k = 0; k < 72; ++k) EXPECT_NEAR(h[k], h2[k], 1e-12 * h[k]) << k;
  EXPECT_GT(h.maxCoeff(), 1e5);  // the step raises a hill
}

// --- the navigator's options: sectors read by their known cells, pooled neighbours ------

namespace {

// K_k: weight of the cells of sector k whose TI is known (not NaN) [cells].
Eigen::VectorXd known_weights(const PolarHistogram& ph, const GridD& ti) {
  Eigen::VectorXd w = Eigen::VectorXd::Zero(ph.params().sectors);
  const auto& st = ph.sector_table();
  for (int r = 0; r < st.rows(); ++r)
    for (int c = 0; c < st.cols(); ++c)
      if (st(r, c) >= 0 && !std::isnan(ti(r, c))) w[st(r, c)] += ph.weight_table_cells()(r, c);
  return w;
}

// A uniform TI τ within `radius_cells` of the RGC, unknown beyond.
GridD disc_ti(double tau, double radius_cells) {
  GridD ti(55, 55);
  for (int r = 0; r < 55; ++r)
    for (int c = 0; c < 55; ++c) ti(r, c) = std::hypot(r - 27, c - 27) <= radius_cells ? tau : kNaN;
  return ti;
}

}  // namespace

TEST(PolarHistogram, KnownWeightFloorReadsAPartSeenSectorByItsSeenCells) {
  // Uniform τ = 2 known only within 1 m: with f = 1 (Eq. 20, equalised) sector k reads
  // τ²·W̄·cs·K_k/W_k; with f = 0.25 it reads τ²·W̄·cs·min(1, K_k/(f·W_k)), the full value
  // wherever the seen cells hold a quarter of the sector's weight.
  PolarHistogramParams p;
  p.equalize_sectors = true;
  PolarHistogram plain(p);
  p.known_weight_floor = 0.25;
  PolarHistogram floored(p);
  const GridD ti = disc_ti(2.0, 12.5);
  Eigen::VectorXd h1(72), h2(72);
  plain.accumulate(ti, kCell, h1);
  floored.accumulate(ti, kCell, h2);
  const Eigen::VectorXd w = sector_weights(plain), kn = known_weights(plain, ti);
  const double wbar = w.mean();
  int full = 0;
  for (int k = 0; k < 72; ++k) {
    EXPECT_NEAR(h1[k], 4.0 * wbar * kCell * kn[k] / w[k], 1e-9 * h1[k]) << k;
    const double expected = 4.0 * wbar * kCell * std::min(1.0, kn[k] / (0.25 * w[k]));
    EXPECT_NEAR(h2[k], expected, 1e-9 * expected) << k;
    full += kn[k] >= 0.25 * w[k];
  }
  EXPECT_GT(full, 0);
  EXPECT_LT(full, 72);  // both branches are exercised
}

TEST(PolarHistogram, PoolingSpreadsASectorOverItsNeighboursWithTriangularWeights) {
  // Every TI known, 0 except τ = 3 in sector 10: with l = 1 sector j reads
  // cs·W̄·a_{j−10}·S_10 / Σ_i a_i·W_{j+i} (a = 1, 2, 1), nothing outside 9 … 11.
  PolarHistogramParams p;
  p.equalize_sectors = true;
  PolarHistogram single(p);
  p.pool_sectors = 1;
  PolarHistogram pooled(p);
  GridD ti = GridD::Zero(55, 55);
  const auto& st = single.sector_table();
  double s10 = 0.0;
  for (int r = 0; r < 55; ++r)
    for (int c = 0; c < 55; ++c)
      if (st(r, c) == 10) {
        ti(r, c) = 3.0;
        s10 += 9.0 * single.weight_table_cells()(r, c);
      }
  Eigen::VectorXd h(72);
  pooled.accumulate(ti, kCell, h);
  const Eigen::VectorXd w = sector_weights(single);
  const double wbar = w.mean();
  for (int j = 0; j < 72; ++j) {
    const int off = j - 10;
    if (std::abs(off) > 1) {
      EXPECT_EQ(h[j], 0.0) << j;
      continue;
    }
    const double denom = w[(j + 71) % 72] + 2.0 * w[j] + w[(j + 1) % 72];
    const double expected = kCell * wbar * (2 - std::abs(off)) * s10 / denom;
    EXPECT_NEAR(h[j], expected, 1e-9 * expected) << j;
  }
  // A uniform TI reads τ²·W̄·cs in every sector, pooled or not.
  pooled.accumulate(GridD::Constant(55, 55, 2.0), kCell, h);
  for (int k = 0; k < 72; ++k) EXPECT_NEAR(h[k], 4.0 * wbar * kCell, 1e-9 * h[k]) << k;
}

TEST(PolarHistogram, APooledSectorWithoutKnownCellsReadsItsNeighbours) {
  // The sector just below 0° holds no cell within 0.96 m; beyond a ramp's crest it may hold
  // no known cell at all. On its own it reads 0 (free); pooled, it reads its neighbours.
  PolarHistogramParams p;
  p.equalize_sectors = true;
  p.known_weight_floor = 0.25;
  PolarHistogram own(p);
  p.pool_sectors = 1;
  PolarHistogram pooled(p);
  GridD ti = GridD::Constant(55, 55, 2.0);
  const auto& st = own.sector_table();
  for (int r = 0; r < 55; ++r)
    for (int c = 0; c < 55; ++c)
      if (st(r, c) == 71) ti(r, c) = kNaN;
  Eigen::VectorXd h_own(72), h_pooled(72);
  own.accumulate(ti, kCell, h_own);
  pooled.accumulate(ti, kCell, h_pooled);
  const double full = 4.0 * sector_weights(own).mean() * kCell;
  EXPECT_EQ(h_own[71], 0.0);
  EXPECT_NEAR(h_pooled[71], full, 1e-9 * full);
  EXPECT_NEAR(h_pooled[0], full, 1e-9 * full);
}

TEST(PolarHistogram, PoolAndFloorParametersAreChecked) {
  PolarHistogramParams p;
  p.pool_sectors = 36;  // must stay below half the sectors
  EXPECT_THROW(PolarHistogram{p}, std::invalid_argument);
  p.pool_sectors = -1;
  EXPECT_THROW(PolarHistogram{p}, std::invalid_argument);
  p.pool_sectors = 1;
  for (double f : {0.0, -0.1, 1.5, kNaN}) {
    p.known_weight_floor = f;
    EXPECT_THROW(PolarHistogram{p}, std::invalid_argument) << f;
  }
}

TEST(PolarHistogram, CellsBeyondTheGoalTakeNoPart) {
  // A wall 1 m ahead (+x) of the RGC: with the goal 0.6 m ahead it is no part of the PTI,
  // and sector 0 reads what flat ground reads; every other sector is untouched.
  PolarHistogramParams p;
  p.equalize_sectors = true;
  p.pool_sectors = 1;
  p.known_weight_floor = 0.25;
  TraversabilityParams tp;
  const int ws = p.window_size, g = ws + 2 * tp.patch_half_size, half = g / 2;
  GridD flat = GridD::Zero(g, g), wall = GridD::Zero(g, g);
  for (int r = 0; r < g; ++r)
    for (int c = 0; c < g; ++c) wall(r, c) = (c - half) * kCell >= 1.0 ? 0.5 : 0.0;
  const GridU8 seen = GridU8::Ones(g, g);
  PolarHistogram ph(p, tp);
  Eigen::VectorXd h_flat(p.sectors), h_wall(p.sectors), h_goal(p.sectors), h_flat_goal(p.sectors);
  ph.compute(flat, seen, kCell, h_flat);
  ph.compute(wall, seen, kCell, h_wall);
  ph.compute(wall, seen, kCell, h_goal, 0.6);
  ph.compute(flat, seen, kCell, h_flat_goal, 0.6);
  EXPECT_GT(h_wall[0], 100.0 * (h_flat[0] + 1.0));
  EXPECT_NEAR(h_goal[0], h_flat_goal[0], 1e-9);
  EXPECT_NEAR(h_goal[36], h_wall[36], 1e-9 * (1.0 + h_wall[36]));  // behind the robot: no wall either way
  EXPECT_THROW(ph.compute(wall, seen, kCell, h_goal, std::nan("")), std::invalid_argument);
}
