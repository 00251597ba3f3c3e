// Extended terrain map (Eqs. 12–14, docs/terrain-map.md): values derived by hand from the equations,
// and drives past curbs, ramps and boxes ray-cast from the sensor model.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <vector>

#include "ptinav/sensor_model.hpp"
#include "ptinav/terrain_map.hpp"

using namespace ptinav;

namespace {

constexpr double kAxleHeight = 0.0975;    // P3-DX wheel radius (195 mm wheels), docs/conventions.md
constexpr double kGround = -kAxleHeight;  // flat ground in n for a robot standing at z = 0

// Bearings β_i = (i − 90)° for i = first … last (docs/conventions.md).
Eigen::VectorXd bearings_deg(int first_deg, int last_deg) {
  Eigen::VectorXd b(last_deg - first_deg + 1);
  for (int k = 0; k < b.size(); ++k) b[k] = deg2rad(first_deg + k);
  return b;
}

// Receiver origin in the body frame: (m, 0, g+h) + Ry(α)·(b, 0, p).
Eigen::Vector3d receiver_in_body(const MountParams& mt) {
  const double sa = std::sin(mt.tilt_rad), ca = std::cos(mt.tilt_rad);
  return Eigen::Vector3d(mt.bracket_x_m + ca * mt.receiver_x_m + sa * mt.receiver_z_m, 0.0,
                         mt.bracket_z_m - sa * mt.receiver_x_m + ca * mt.receiver_z_m);
}

// Range at bearing β to flat ground kGround for a level robot: the ray direction in b is
// (cos α cos β, sin β, −sin α cos β).
double flat_ground_range(const MountParams& mt, double beta) {
  return (receiver_in_body(mt).z() - kGround) / (std::sin(mt.tilt_rad) * std::cos(beta));
}

using HeightField = std::function<double(double, double)>;

// First hit of the beam with the surface z = height(x, y) in n: march, then bisect.
double ray_cast(const Pose& pose, const MountParams& mt, double beta, const HeightField& height,
                double max_range = 8.0) {
  const Eigen::Vector3d o = beam_point(pose, mt, 0.0, beta);
  const Eigen::Vector3d d = beam_point(pose, mt, 1.0, beta) - o;
  auto below = [&](double s) {
    const Eigen::Vector3d p = o + s * d;
    return p.z() <= height(p.x(), p.y());
  };
  double prev = 0.0;
  for (double s = 0.01; s <= max_range; s += 0.01) {
    if (below(s)) {
      double lo = prev, hi = s;
      for (int k = 0; k < 40; ++k) {
        const double mid = 0.5 * (lo + hi);
        (below(mid) ? hi : lo) = mid;
      }
      return hi;
    }
    prev = s;
  }
  return std::numeric_limits<double>::quiet_NaN();  // no echo
}

// Deterministic small range noise (uniform in ±amplitude).
struct Lcg {
  std::uint32_t s = 12345u;
  double next(double amplitude) {
    s = s * 1664525u + 1013904223u;
    return amplitude * (2.0 * (s >> 8) / 16777215.0 - 1.0);
  }
};

struct DriveResult {
  int removed = 0;
  int registered = 0;
};

// Drives along +x on flat ground at 0.5 m/s, one scan every 13.3 ms (paper §7.2), from x0 to
// x1, registering ray-cast scans of `height` (bearings −45° … +45°).
DriveResult drive(TerrainMap& map, const HeightField& height, double x0, double x1,
                  const std::function<void(int, const Pose&)>& after_scan = nullptr) {
  const MountParams mt;
  const Eigen::VectorXd bearings = bearings_deg(-45, 45);
  Eigen::VectorXd ranges(bearings.size());
  Lcg noise;
  DriveResult result;
  const double step = 0.5 * 0.0133;
  Pose previous{x0, 0.0, 0.0, 0.0, 0.0, 0.0};
  int scan = 0;
  for (double x = x0; x <= x1; x += step, ++scan) {
    const Pose pose{x, 0.0, 0.0, 0.0, 0.0, 0.0};
    for (Eigen::Index k = 0; k < bearings.size(); ++k) {
      ranges[k] = ray_cast(pose, mt, bearings[k], height) + noise.next(0.005);
    }
    const RegistrationStats st = map.register_scan(pose, previous, mt, ranges, bearings);
    result.removed += st.cells_removed;
    result.registered += st.returns_registered;
    if (after_scan) after_scan(scan, pose);
    previous = pose;
  }
  return result;
}

// Fills a square of cells with `hits` returns each at height z (Δz_max generous).
void fill(TerrainMap& map, int i0, int i1, int j0, int j1, double z, int hits) {
  const double cs = map.params().cell_size_m;
  for (int i = i0; i <= i1; ++i) {
    for (int j = j0; j <= j1; ++j) {
      for (int k = 0; k < hits; ++k) map.register_point((i + 0.5) * cs, (j + 0.5) * cs, z, 0.01);
    }
  }
}

}  // namespace

// --- Eqs. 13 and 14 -------------------------------------------------------------

TEST(TerrainMap, UnseenCellTakesTheFirstReturnAndCertaintyA) {
  TerrainMap map;
  EXPECT_EQ(map.certainty_at(2, 3), 0);
  ASSERT_TRUE(map.register_point(0.2, 0.25, -1.25, 0.0));
  EXPECT_EQ(map.certainty_at(2, 3), 3);
  EXPECT_DOUBLE_EQ(map.elevation_at(2, 3), -1.25);  // lower than the initial h = 0: c = 0 wins
}

TEST(TerrainMap, CertaintyRisesByThreePerConsistentHitAndSaturatesAfter85Hits) {
  TerrainMap map;
  for (int hit = 1; hit <= 90; ++hit) {
    map.register_point(0.01, 0.01, 0.2, 0.0);  // |z − h| = 0 ≤ Δz_max
    EXPECT_EQ(map.certainty_at(0, 0), std::min(255, 3 * hit)) << "after hit " << hit;
  }
  EXPECT_FLOAT_EQ(static_cast<float>(map.elevation_at(0, 0)), 0.2f);
}

TEST(TerrainMap, ReturnViolatingTheBoundKeepsCertaintyButAHigherZRaisesElevation) {
  TerrainMap map;
  map.register_point(0.01, 0.01, 0.00, 0.05);  // first hit: c = 3, h = 0
  map.register_point(0.02, 0.02, 0.10, 0.05);  // |0.10 − 0| > 0.05: c stays, Eq. 14 raises h
  EXPECT_EQ(map.certainty_at(0, 0), 3);
  EXPECT_NEAR(map.elevation_at(0, 0), 0.10, 1e-7);
  map.register_point(0.03, 0.03, 0.02, 0.05);  // |0.02 − 0.10| > 0.05, and lower: nothing
  EXPECT_EQ(map.certainty_at(0, 0), 3);
  EXPECT_NEAR(map.elevation_at(0, 0), 0.10, 1e-7);
  map.register_point(0.04, 0.04, 0.07, 0.05);  // consistent but lower: c rises, h stays
  EXPECT_EQ(map.certainty_at(0, 0), 6);
  EXPECT_NEAR(map.elevation_at(0, 0), 0.10, 1e-7);
}

TEST(TerrainMap, ScanReturnsInOneCellAreJudgedAgainstTheRangeErrorBound) {
  // A level robot at rest: Δz_max = |∂z/∂l|·δl = sin α · 0.032 at β = 0 (5.56 mm).
  const MountParams mt;
  TerrainMap map;
  const Pose pose;
  const Eigen::Vector3d r = receiver_in_body(mt);
  const double ca = std::cos(mt.tilt_rad), sa = std::sin(mt.tilt_rad);
  // Ranges whose points lie in cell i = 25 (x ∈ [2.00, 2.08)): x = r.x + l cos α.
  const double l1 = (2.005 - r.x()) / ca;
  const double l2 = (2.075 - r.x()) / ca;  // 7 cm further: z lower by 0.07·tan α = 12.3 mm
  const double l3 = l1 + 0.02;             // z lower by 0.02·sin α = 3.5 mm ≤ 5.56 mm
  Eigen::VectorXd ranges(3), bearings = Eigen::VectorXd::Zero(3);
  ranges << l1, l2, l3;
  const RegistrationStats st = map.register_scan(pose, pose, mt, ranges, bearings);
  const CellIndex cell = map.cell_of(2.04, 0.0);
  ASSERT_EQ(map.cell_of(r.x() + l2 * ca, 0.0), cell);
  EXPECT_EQ(st.returns_registered, 3);
  EXPECT_EQ(st.new_cells, 1);
  EXPECT_EQ(st.consistent_hits, 2);  // the first (c was 0) and the third
  EXPECT_EQ(st.inconsistent_hits, 1);
  EXPECT_EQ(map.certainty_at(cell.i, cell.j), 6);
  EXPECT_NEAR(map.elevation_at(cell.i, cell.j), r.z() - l1 * sa, 1e-6);  // the highest
}

// --- Eq. 12 -----------------------------------------------------------------------

TEST(TerrainMap, BoundOfAPureForwardStepIsStepTimesTanAlphaPlusTheRangeTerm) {
  const MountParams mt;
  const Pose before;
  Pose after;
  after.x = 0.05;
  const double beta = 0.3;
  // Level pose: ∂z/∂l = −sin α cos β; ∂z/∂φ, ∂z/∂θ multiply zero angle changes.
  const double expected = 0.05 * std::tan(mt.tilt_rad) + std::sin(mt.tilt_rad) * std::cos(beta) * 0.032;
  EXPECT_NEAR(motion_continuity_bound(after, before, mt, 2.0, beta, 0.032), expected, 1e-15);
}

TEST(TerrainMap, BoundOfAGeneralPoseChangeSumsEveryTermOfEq12) {
  const MountParams mt;
  const Pose before{1.0, 2.0, 0.00, deg2rad(1), deg2rad(-2), deg2rad(359)};
  const Pose after{1.03, 2.04, 0.01, deg2rad(3), deg2rad(-1), deg2rad(2)};
  const double l = 2.2, beta = deg2rad(-40);
  // Hand assembly from the sensor model: the body axes of `after`, its partials, and the
  // angle changes (yaw wraps from 359° to 2°, but ∂z/∂ψ = 0 anyway).
  const Eigen::Matrix3d r = rotation_nb(after);
  const Eigen::Vector3d d(0.03, 0.04, 0.01);
  const double ds_fwd = r.col(0).dot(d), ds_lat = r.col(1).dot(d);
  const HeightPartials hp = height_partials(after, mt, l, beta);
  const double expected = std::abs(ds_lat * std::tan(after.roll)) +
                          std::abs(ds_fwd * std::tan(after.pitch + mt.tilt_rad)) + 0.01 +
                          std::abs(hp.dz_dyaw * deg2rad(3)) + std::abs(hp.dz_dpitch * deg2rad(1)) +
                          std::abs(hp.dz_droll * deg2rad(2)) + std::abs(hp.dz_drange) * 0.032;
  EXPECT_NEAR(motion_continuity_bound(after, before, mt, l, beta, 0.032), expected, 1e-12);
  // A roll change across ±180° counts as the short way round: 2° here, not 358°.
  Pose b2 = before, a2 = after;
  b2.roll = deg2rad(179);
  a2.roll = deg2rad(-179);
  const HeightPartials hp2 = height_partials(a2, mt, l, beta);
  const Eigen::Matrix3d r2 = rotation_nb(a2);
  const double expected2 = std::abs(r2.col(1).dot(d) * std::tan(a2.roll)) +
                           std::abs(r2.col(0).dot(d) * std::tan(a2.pitch + mt.tilt_rad)) + 0.01 +
                           std::abs(hp2.dz_dpitch * deg2rad(1)) + std::abs(hp2.dz_droll * deg2rad(2)) +
                           std::abs(hp2.dz_drange) * 0.032;
  EXPECT_NEAR(motion_continuity_bound(a2, b2, mt, l, beta, 0.032), expected2, 1e-12);
}

// --- registration of whole scans --------------------------------------------------

TEST(TerrainMap, FlatGroundScanLandsAtTheAnalyticHeight) {
  const MountParams mt;
  TerrainMap map;
  const Pose pose{3.0, -2.0, 0.0, 0.0, 0.0, 0.7};
  const Eigen::VectorXd bearings = bearings_deg(-75, 75);
  Eigen::VectorXd ranges(bearings.size());
  for (Eigen::Index k = 0; k < ranges.size(); ++k) ranges[k] = flat_ground_range(mt, bearings[k]);
  const RegistrationStats st = map.register_scan(pose, pose, mt, ranges, bearings);
  EXPECT_EQ(st.returns_registered, 151);
  EXPECT_EQ(st.inconsistent_hits, 0);
  EXPECT_EQ(st.cells_removed, 0);
  int certainty_sum = 0;
  for (Eigen::Index k = 0; k < ranges.size(); ++k) {
    const Eigen::Vector3d p = beam_point(pose, mt, ranges[k], bearings[k]);
    ASSERT_NEAR(p.z(), kGround, 1e-12);
    const CellIndex c = map.cell_of(p.x(), p.y());
    EXPECT_NEAR(map.elevation_at(c.i, c.j), kGround, 1e-7);
    EXPECT_EQ(map.certainty_at(c.i, c.j) % 3, 0);
  }
  const SeenCells cells = map.seen_cells();
  for (std::uint8_t c : cells.certainty) certainty_sum += c;
  EXPECT_EQ(certainty_sum, 3 * 151);  // every return was a consistent hit
  EXPECT_EQ(static_cast<std::size_t>(st.new_cells), cells.i.size());
  EXPECT_EQ(map.last_changed_cells().size(), cells.i.size());
}

TEST(TerrainMap, MaskedAndInvalidReturnsAreCountedAndNotRegistered) {
  const MountParams mt;
  TerrainMap map;
  Eigen::VectorXd ranges(5), bearings(5);
  ranges << 2.0, std::nan(""), -1.0, 2.0, 1e300;
  bearings << 0.0, 0.1, 0.2, std::numeric_limits<double>::infinity(), 0.0;
  KeepMask keep(5);
  keep << false, true, true, true, true;
  const RegistrationStats st = map.register_scan(Pose{}, Pose{}, mt, ranges, bearings, keep);
  EXPECT_EQ(st.returns_masked, 1);
  EXPECT_EQ(st.returns_invalid, 4);
  EXPECT_EQ(st.returns_registered, 0);
  EXPECT_EQ(map.tile_count(), 0u);
  Pose bad;
  bad.yaw = std::nan("");
  EXPECT_THROW(map.register_scan(bad, Pose{}, mt, ranges, bearings, keep), std::invalid_argument);
  EXPECT_THROW(map.register_scan(Pose{}, Pose{}, mt, ranges, bearings_deg(0, 1)), std::invalid_argument);
}

// --- storage ------------------------------------------------------------------------

TEST(TerrainMap, MemoryGrowsWithTheSweptAreaNotTheBoundingBox) {
  const MountParams mt;
  TerrainMap map;  // 64-cell tiles: 5.12 m squares
  const Eigen::VectorXd bearings = bearings_deg(-45, 45);
  Eigen::VectorXd ranges(bearings.size());
  for (Eigen::Index k = 0; k < ranges.size(); ++k) ranges[k] = flat_ground_range(mt, bearings[k]);
  // Footprint of the scan: x from 2.4 m to 2.9 m ahead, |y| ≤ 2.63 m (the ±45° beams):
  // with y in [−2.63, 2.63] it spans the tile rows j = −1 and 0.
  Pose previous;
  for (int s = 0; s <= 1000; ++s) {
    const Pose pose{static_cast<double>(s), 0.0, 0.0, 0.0, 0.0, 0.0};
    map.register_scan(pose, previous, mt, ranges, bearings);
    previous = pose;
  }
  // Footprints cover x ∈ [2.4, 1002.9]: tile columns 0 … 195 in both rows.
  EXPECT_EQ(map.tile_count(), 2u * 196u);
  const std::size_t tile_payload = 64 * 64 * (sizeof(float) + 1);
  const std::size_t after_line = map.memory_bytes();
  EXPECT_GE(after_line, map.tile_count() * tile_payload);
  EXPECT_LE(after_line, map.tile_count() * (tile_payload + 512) + (1u << 16));
  // A jump 100 km away allocates only the tiles it touches, not the box in between.
  const Pose far{1e5, -1e5, 0.0, 0.0, 0.0, 0.0};
  const RegistrationStats st = map.register_scan(far, far, mt, ranges, bearings);
  EXPECT_EQ(st.tiles_allocated, 2);
  EXPECT_EQ(map.tile_count(), 2u * 196u + 2u);
  EXPECT_LE(map.memory_bytes(), after_line + 2 * (tile_payload + 512) + (1u << 16));
}

TEST(TerrainMap, NegativeCoordinatesUseFloorDivision) {
  TerrainMap map;
  EXPECT_EQ(map.cell_of(-0.01, -0.08), (CellIndex{-1, -1}));
  EXPECT_EQ(map.cell_of(-0.0800001, 0.0), (CellIndex{-2, 0}));
  EXPECT_EQ(map.cell_of(0.0, 0.0799999), (CellIndex{0, 0}));
  EXPECT_NEAR(map.cell_center(-1, -1).x(), -0.04, 1e-15);
  EXPECT_NEAR(map.cell_center(-1, -1).y(), -0.04, 1e-15);
  // y = −5.13 m is cell −65 (−64.125 rounded down), in tile row −2; cell −64 is in row −1.
  map.register_point(-0.01, -5.13, 0.3, 0.0);
  map.register_point(-0.01, -5.11, 0.4, 0.0);
  EXPECT_EQ(map.tile_count(), 2u);
  EXPECT_NEAR(map.elevation_at(-1, -65), 0.3, 1e-7);
  EXPECT_NEAR(map.elevation_at(-1, -64), 0.4, 1e-7);
  EXPECT_EQ(map.certainty_at(0, -65), 0);
  EXPECT_EQ(map.certainty_at(-1, -66), 0);
  EXPECT_THROW(map.cell_of(std::nan(""), 0.0), std::out_of_range);
  EXPECT_THROW(map.cell_of(0.0, 1e12), std::out_of_range);
}

// --- windows --------------------------------------------------------------------------

TEST(TerrainMap, WindowRowsGoWithYAndColumnsWithX) {
  TerrainMap map;
  const double cs = map.params().cell_size_m;
  // One marked cell at (center_i + 2, center_j − 3).
  map.register_point((-10 + 2 + 0.5) * cs, (7 - 3 + 0.5) * cs, 0.4, 0.0);
  ElevationGrid h(9, 9);
  SeenGrid seen(9, 9);
  CertaintyGrid c(9, 9);
  map.extract_window(-10, 7, 9, h, seen, c);
  // Element [r, c] is cell (−10 − 4 + c, 7 − 4 + r): c = 6, r = 1.
  for (int r = 0; r < 9; ++r) {
    for (int col = 0; col < 9; ++col) {
      const bool marked = (r == 1 && col == 6);
      EXPECT_EQ(seen(r, col), marked) << r << "," << col;
      EXPECT_NEAR(h(r, col), marked ? 0.4 : 0.0, 1e-7);
      EXPECT_EQ(c(r, col), marked ? 3 : 0);
    }
  }
  EXPECT_THROW(map.extract_window(0, 0, 8, h, seen), std::invalid_argument);
}

TEST(TerrainMap, WindowAcrossTileBordersMatchesCellLookups) {
  TerrainMapParams p;
  p.tile_size_cells = 4;  // many small tiles: the window crosses several borders
  TerrainMap map(p);
  for (int i = -7; i <= 6; ++i) {
    for (int j = -5; j <= 9; ++j) {
      if ((i * 7 + j * 3) % 4 == 0) continue;  // leave some holes
      map.register_point((i + 0.5) * 0.08, (j + 0.5) * 0.08, 0.01 * i - 0.002 * j, 0.0);
    }
  }
  ElevationGrid h(11, 11);
  SeenGrid seen(11, 11);
  map.extract_window(-1, 2, 11, h, seen);
  for (int r = 0; r < 11; ++r) {
    for (int col = 0; col < 11; ++col) {
      const int i = -1 - 5 + col, j = 2 - 5 + r;
      EXPECT_EQ(seen(r, col), map.seen(i, j));
      EXPECT_DOUBLE_EQ(h(r, col), map.elevation_at(i, j));
    }
  }
  EXPECT_GT(seen.count(), 60);
}

// --- the certainty-assisted filter, cell by cell ----------------------------------

TEST(TerrainMap, FilterRemovesAnIsolatedLowCertaintySpike) {
  // Eight ground neighbours seen 10 times (c = 30) around a cell seen once (c = 3).
  TerrainMap map;
  for (int i = -1; i <= 1; ++i) {
    for (int j = -1; j <= 1; ++j) {
      if (i != 0 || j != 0) fill(map, i, i, j, j, 0.0, 10);
    }
  }
  EXPECT_EQ(map.filter_cells({}), 0);                 // no candidates, nothing happens
  map.register_point(0.04, 0.04, 0.06, 0.0);          // 6 cm above all: 3 + 12 ≤ 30
  EXPECT_EQ(map.filter_cells({CellIndex{1, 1}}), 1);  // found as a neighbour of a candidate
  EXPECT_EQ(map.certainty_at(0, 0), 0);
  EXPECT_EQ(map.elevation_at(0, 0), 0.0);
  EXPECT_EQ(map.seen_cell_count(), 8u);
  // A pit is removed the same way.
  map.register_point(0.04, 0.04, -0.06, 0.0);
  EXPECT_EQ(map.filter_cells({CellIndex{0, 0}}), 1);
  // Kept: 4.9 cm above is not more than 5 cm.
  map.register_point(0.04, 0.04, 0.049, 0.0);
  EXPECT_EQ(map.filter_cells({CellIndex{0, 0}}), 0);
  EXPECT_EQ(map.certainty_at(0, 0), 3);
}

TEST(TerrainMap, FilterKeepsASpikeWhoseCertaintyIsNotLowComparedWithItsNeighbours) {
  TerrainMap map;
  for (int i = -1; i <= 1; ++i) {
    for (int j = -1; j <= 1; ++j) {
      if (i != 0 || j != 0) fill(map, i, i, j, j, 0.0, 5);  // c = 15
    }
  }
  fill(map, 0, 0, 0, 0, 0.3, 2);  // c = 6: 6 + 12 > 15
  EXPECT_EQ(map.filter_cells({CellIndex{0, 0}}), 0);
  fill(map, 1, 1, 1, 1, 0.0, 1);  // one neighbour at 18 does not move the lower median
  EXPECT_EQ(map.filter_cells({CellIndex{0, 0}}), 0);
  for (int i = -1; i <= 1; ++i) fill(map, i, i, -1, -1, 0.0, 1);  // 4 of 8 at 18
  EXPECT_EQ(map.filter_cells({CellIndex{0, 0}}), 0);
  fill(map, -1, -1, 0, 0, 0.0, 1);  // 5 of 8 at 18: the lower median reaches 6 + 12
  EXPECT_EQ(map.filter_cells({CellIndex{0, 0}}), 1);
}

TEST(TerrainMap, FilterKeepsACellAtTheFrontierOfTheSeenArea) {
  TerrainMap map;
  // Seen ground behind (j = −1) and beside (j = 0); nothing ahead (j = +1): 5 neighbours.
  fill(map, -1, 1, -1, -1, 0.0, 20);
  fill(map, -1, -1, 0, 0, 0.0, 20);
  fill(map, 1, 1, 0, 0, 0.0, 20);
  fill(map, 0, 0, 0, 0, 0.3, 1);
  EXPECT_EQ(map.filter_cells({CellIndex{0, 0}}), 0);
  fill(map, 0, 0, 1, 1, 0.0, 20);  // a sixth neighbour: now it is isolated
  EXPECT_EQ(map.filter_cells({CellIndex{0, 0}}), 1);
}

TEST(TerrainMap, FilterKeepsAFreshCurbEdgeAndASmallBox) {
  TerrainMap map;
  // Street (z = 0, well seen) with a curb row j = 0 just seen once at 12 cm, and the curb
  // top beyond it not yet seen: every curb cell has curb neighbours at its own height.
  fill(map, -3, 3, -3, -1, 0.0, 30);
  fill(map, -3, 3, 0, 0, 0.12, 1);
  fill(map, -3, 3, 1, 1, 0.12, 1);
  std::vector<CellIndex> all;
  for (int i = -3; i <= 3; ++i)
    for (int j = -3; j <= 1; ++j) all.push_back({i, j});
  EXPECT_EQ(map.filter_cells(all), 0);
  // A 3 × 3-cell box 30 cm tall, seen once, on well-seen ground: its corners have three
  // box neighbours, its middle eight.
  TerrainMap box2;
  for (int i = -4; i <= 4; ++i) {
    for (int j = -4; j <= 4; ++j) {
      const bool on_box = std::abs(i) <= 1 && std::abs(j) <= 1;
      fill(box2, i, i, j, j, on_box ? 0.30 : 0.0, on_box ? 1 : 30);
    }
  }
  all.clear();
  for (int i = -4; i <= 4; ++i)
    for (int j = -4; j <= 4; ++j) all.push_back({i, j});
  EXPECT_EQ(box2.filter_cells(all), 0);
  EXPECT_EQ(box2.seen_cell_count(), 81u);
}

// --- the certainty-assisted filter on ray-cast drives -------------------------------

// On flat ground the scan plane meets the ground in the line x = x_robot + 2.75 m
// (receiver 0.457 m above the ground, 10° down); on a raised surface it meets it sooner.

TEST(TerrainMap, DrivingTowardACurbMapsItsEdgeAndRemovesNothing) {
  const double curb_x = 3.0;
  const HeightField curb = [&](double x, double) { return kGround + (x >= curb_x ? 0.12 : 0.0); };
  TerrainMap map;
  const DriveResult r = drive(map, curb, 0.0, 1.6);
  EXPECT_EQ(r.removed, 0);
  // Cell 37 ([2.96, 3.04)) straddles the curb: its h is the top. Every cell of the band
  // |y| < 0.8 m from x = 2.72 m to 3.6 m is seen, at street or top height.
  for (int j = -10; j < 10; ++j) {
    for (int i = 34; i <= 44; ++i) {
      ASSERT_TRUE(map.seen(i, j)) << i << "," << j;
      const double expected = kGround + (i >= 37 ? 0.12 : 0.0);
      EXPECT_NEAR(map.elevation_at(i, j), expected, 0.004) << i << "," << j;
    }
  }
}

TEST(TerrainMap, DrivingTowardARampMapsItsSlopeAndRemovesNothing) {
  // 10° ramp rising along +x from x = 2.6 m.
  const double slope = std::tan(deg2rad(10));
  const HeightField ramp = [&](double x, double) {
    return kGround + (x > 2.6 ? std::min(x - 2.6, 2.0) * slope : 0.0);
  };
  TerrainMap map;
  const DriveResult r = drive(map, ramp, 0.0, 2.0);
  EXPECT_EQ(r.removed, 0);
  for (int j = -8; j < 8; ++j) {
    for (int i = 34; i <= 44; ++i) {  // x from 2.72 m to 3.6 m: on the ramp
      ASSERT_TRUE(map.seen(i, j)) << i << "," << j;
      // h is the highest hit in the cell: at most the ramp at the cell's far edge, and
      // above the ramp at its near edge.
      const double far_edge = ramp((i + 1) * 0.08, 0.0);
      EXPECT_LE(map.elevation_at(i, j), far_edge + 0.002) << i << "," << j;
      EXPECT_GE(map.elevation_at(i, j), far_edge - 0.08 * slope - 0.002) << i << "," << j;
    }
  }
}

TEST(TerrainMap, DrivingTowardBoxesMapsThemAndRemovesNothing) {
  // Box A: 20 cm tall, 3 × 3 cells (x ∈ [3.04, 3.28), y ∈ [0.40, 0.64)).
  // Box B: 50 cm tall, taller than the scanner, 5 × 5 cells (x ∈ [3.20, 3.60),
  // y ∈ [−0.64, −0.24)): only its front face is ever hit.
  const HeightField boxes = [](double x, double y) {
    if (x >= 3.04 && x < 3.28 && y >= 0.40 && y < 0.64) return kGround + 0.20;
    if (x >= 3.20 && x < 3.60 && y >= -0.64 && y < -0.24) return kGround + 0.50;
    return kGround;
  };
  TerrainMapParams no_filter;
  no_filter.filter_enabled = false;
  TerrainMap on, off(no_filter);
  const DriveResult r = drive(on, boxes, 0.0, 2.0);
  drive(off, boxes, 0.0, 2.0);
  EXPECT_EQ(r.removed, 0);
  // Box A's top is mapped at 20 cm.
  for (int i = 38; i <= 40; ++i) {
    for (int j = 5; j <= 7; ++j) {
      EXPECT_NEAR(on.elevation_at(i, j), kGround + 0.20, 0.003) << i << "," << j;
    }
  }
  // Box B's front cells hold the highest point of the face hit so far: from x = 2.0 m
  // the central beam meets the face (x = 3.2 m) 0.457 − tan α·(3.2 − 2.16) ≈ 0.27 m up.
  for (int j = -7; j <= -4; ++j) {
    const double h = std::max(on.elevation_at(39, j), on.elevation_at(40, j)) - kGround;
    EXPECT_GT(h, 0.22) << j;
    EXPECT_LT(h, 0.28) << j;
  }
  // With nothing removed the map equals the unfiltered one.
  const SeenCells a = on.seen_cells(), b = off.seen_cells();
  EXPECT_EQ(a.i, b.i);
  EXPECT_EQ(a.j, b.j);
  EXPECT_EQ(a.elevation_m, b.elevation_m);
  EXPECT_EQ(a.certainty, b.certainty);
}

TEST(TerrainMap, DrivingOverANoiseSpikeRemovesItOnTheFly) {
  // A bump jolts the robot nose up by 3° for one scan, and that scan's return at β = 0
  // comes back 20 % short: a point 10 cm above the ground, 0.7 m beyond the scan line.
  const MountParams mt;
  const HeightField flat = [](double, double) { return kGround; };
  CellIndex spike_cell{};
  double spike_z = 0.0;
  auto make = [&](bool filter_on) {
    TerrainMapParams p;
    p.filter_enabled = filter_on;
    return TerrainMap(p);
  };
  for (const bool filter_on : {true, false}) {
    TerrainMap map = make(filter_on);
    int removed = 0;
    const DriveResult first = drive(map, flat, 0.0, 0.3);
    const Pose at{0.3, 0.0, 0.0, 0.0, 0.0, 0.0};
    const Pose jolt{0.3, 0.0, 0.0, 0.0, deg2rad(-3), 0.0};
    Eigen::VectorXd range(1), bearing = Eigen::VectorXd::Zero(1);
    range[0] = 0.8 * ray_cast(jolt, mt, 0.0, flat);
    const Eigen::Vector3d p = beam_point(jolt, mt, range[0], 0.0);
    spike_cell = map.cell_of(p.x(), p.y());
    spike_z = p.z();
    ASSERT_GT(p.z() - kGround, 0.09);
    ASSERT_EQ(map.certainty_at(spike_cell.i, spike_cell.j), 0);  // ahead of the seen area
    map.register_scan(jolt, at, mt, range, bearing);
    EXPECT_EQ(map.certainty_at(spike_cell.i, spike_cell.j), 3);
    removed += first.removed;
    removed += drive(map, flat, 0.3, 1.5).removed;
    if (filter_on) {
      EXPECT_EQ(removed, 1);
      // Set back to unseen once its neighbours were seen well; any return after that
      // could only bring it back at ground height.
      const CellIndex& c = spike_cell;
      EXPECT_TRUE(!map.seen(c.i, c.j) || std::abs(map.elevation_at(c.i, c.j) - kGround) < 0.003);
    } else {
      EXPECT_EQ(removed, 0);
      EXPECT_NEAR(map.elevation_at(spike_cell.i, spike_cell.j), spike_z, 1e-6);
      EXPECT_EQ(map.certainty_at(spike_cell.i, spike_cell.j), 3);  // never consistent again
    }
  }
}

TEST(TerrainMap, LastChangedCellsAndRevisionsTrackTheLastScan) {
  const MountParams mt;
  TerrainMap map;
  const Eigen::VectorXd bearings = bearings_deg(-10, 10);
  Eigen::VectorXd ranges(bearings.size());
  for (Eigen::Index k = 0; k < ranges.size(); ++k) ranges[k] = flat_ground_range(mt, bearings[k]);
  map.register_scan(Pose{}, Pose{}, mt, ranges, bearings);
  EXPECT_EQ(map.revision(), 1u);
  const std::vector<CellIndex> first = map.last_changed_cells();
  ASSERT_FALSE(first.empty());
  EXPECT_EQ(map.tile_revision(first[0].i, first[0].j), 1u);
  EXPECT_TRUE(std::is_sorted(first.begin(), first.end(), [](const CellIndex& a, const CellIndex& b) {
    return a.i != b.i ? a.i < b.i : a.j < b.j;
  }));
  // The same scan again: every cell gains certainty, so the same cells change.
  map.register_scan(Pose{}, Pose{}, mt, ranges, bearings);
  EXPECT_EQ(map.last_changed_cells(), first);
  // An empty scan changes nothing but still counts as a revision.
  map.register_scan(Pose{}, Pose{}, mt, Eigen::VectorXd(0), Eigen::VectorXd(0));
  EXPECT_TRUE(map.last_changed_cells().empty());
  EXPECT_EQ(map.revision(), 3u);
  EXPECT_EQ(map.tile_revision(first[0].i, first[0].j), 2u);
  EXPECT_EQ(map.tile_revision(1000, 1000), 0u);
}

TEST(TerrainMap, ImpossibleParametersAreRejected) {
  TerrainMapParams p;
  p.cell_size_m = 0.0;
  EXPECT_THROW(TerrainMap{p}, std::invalid_argument);
  p = TerrainMapParams();
  p.certainty_increment = 0;
  EXPECT_THROW(TerrainMap{p}, std::invalid_argument);
  p = TerrainMapParams();
  p.filter_min_neighbours = 9;
  EXPECT_THROW(TerrainMap{p}, std::invalid_argument);
  p = TerrainMapParams();
  p.tile_size_cells = 48;  // tiles are powers of two
  EXPECT_THROW(TerrainMap{p}, std::invalid_argument);
}

TEST(TerrainMap, DeferredFilterJudgesEveryTouchedCellAtOnce) {
  // The jolt of DrivingOverANoiseSpikeRemovesItOnTheFly, with the filter deferred (as the
  // navigation cycle runs it, once per cycle): nothing is removed during the drive, and
  // filter_pending() finds the spike among all the cells touched since.
  const MountParams mt;
  const HeightField flat = [](double, double) { return kGround; };
  TerrainMap map;
  map.set_filter_deferred(true);
  EXPECT_EQ(map.filter_pending(), 0);
  EXPECT_EQ(drive(map, flat, 0.0, 0.3).removed, 0);
  const Pose at{0.3, 0.0, 0.0, 0.0, 0.0, 0.0};
  const Pose jolt{0.3, 0.0, 0.0, 0.0, deg2rad(-3), 0.0};
  Eigen::VectorXd range(1), bearing = Eigen::VectorXd::Zero(1);
  range[0] = 0.8 * ray_cast(jolt, mt, 0.0, flat);
  const Eigen::Vector3d p = beam_point(jolt, mt, range[0], 0.0);
  const CellIndex spike = map.cell_of(p.x(), p.y());
  map.register_scan(jolt, at, mt, range, bearing);
  EXPECT_EQ(drive(map, flat, 0.3, 1.5).removed, 0);
  EXPECT_EQ(map.certainty_at(spike.i, spike.j), 3);
  EXPECT_EQ(map.filter_pending(), 1);
  EXPECT_FALSE(map.seen(spike.i, spike.j));
  EXPECT_EQ(map.filter_pending(), 0);  // the pending set was consumed
}
