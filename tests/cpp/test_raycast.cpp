// Ray casting into a height field (simulator, docs/simulator.md): hits derived by hand on
// planes and steps, the skip blocks checked against a plain march, and the footprint's
// echo combination (mixed pixels) on a depth edge.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <random>

#include "ptinav/sensor_model.hpp"
#include "ptinav/sim/raycast.hpp"

using namespace ptinav;
using namespace ptinav::sim;

namespace {

// A field whose node (r, c) at (x, y) = (c·res, r·res) has height h(x, y).
HeightField make_field(int rows, int cols, double res, const std::function<double(double, double)>& h,
                       float refl = 0.5f, int block = 8) {
  std::vector<float> heights(static_cast<size_t>(rows) * cols), material(heights.size(), refl);
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c)
      heights[static_cast<size_t>(r) * cols + c] = static_cast<float>(h(c * res, r * res));
  return HeightField(rows, cols, res, heights, material, block);
}

const double kRes = 0.02;

}  // namespace

TEST(HeightField, BilinearHeightReproducesAPlaneAndIsNaNOutside) {
  const HeightField f =
      make_field(51, 101, kRes, [](double x, double y) { return 0.1 * x - 0.05 * y + 0.2; });
  EXPECT_NEAR(f.height(1.237, 0.411), 0.1 * 1.237 - 0.05 * 0.411 + 0.2, 1e-6);
  EXPECT_TRUE(std::isnan(f.height(-0.01, 0.5)));
  EXPECT_TRUE(std::isnan(f.height(0.5, 1.0 + 1e-6)));
  const Eigen::Vector3d n = f.normal(0.7, 0.3);
  const Eigen::Vector3d want = Eigen::Vector3d(-0.1, 0.05, 1.0).normalized();
  EXPECT_NEAR((n - want).norm(), 0.0, 1e-6);
}

TEST(HeightField, RejectsMismatchedArraysAndBadReflectivity) {
  EXPECT_THROW(HeightField(2, 2, 0.02, std::vector<float>(3, 0.f), std::vector<float>(4, 0.f)),
               std::invalid_argument);
  EXPECT_THROW(HeightField(2, 2, 0.02, std::vector<float>(4, 0.f), std::vector<float>(4, 1.5f)),
               std::invalid_argument);
  EXPECT_THROW(HeightField(2, 2, -1.0, std::vector<float>(4, 0.f), std::vector<float>(4, 0.f)),
               std::invalid_argument);
}

TEST(CastRay, SlantedRayHitsFlatGroundAtAnalyticRange) {
  const HeightField f = make_field(101, 201, kRes, [](double, double) { return 0.0; });
  // From (1, 1, 1) along (1, 0, −1)/√2: meets z = 0 at (2, 1, 0), range √2.
  const RayHit h = cast_ray(f, {1.0, 1.0, 1.0}, {1.0, 0.0, -1.0}, 8.0);
  ASSERT_TRUE(h.hit);
  EXPECT_NEAR(h.range_m, std::sqrt(2.0), 1e-6);
  EXPECT_NEAR(h.point.x(), 2.0, 1e-6);
  EXPECT_NEAR(h.point.z(), 0.0, 1e-6);
  EXPECT_NEAR(h.normal.z(), 1.0, 1e-12);
  EXPECT_NEAR(h.reflectivity, 0.5, 1e-7);
}

TEST(CastRay, GrazingRayHitsAnInclinedPlaneAtAnalyticRange) {
  // Plane z = 0.2·x − 0.3; a ray from (0.5, 1, 0.2) descending at 5° along +x.
  const HeightField f = make_field(101, 301, kRes, [](double x, double) { return 0.2 * x - 0.3; });
  const double a = 5.0 * kPi / 180.0;
  const Eigen::Vector3d d(std::cos(a), 0.0, -std::sin(a));
  // o.z + t·d.z = 0.2·(o.x + t·d.x) − 0.3  ⇒  t = (o.z + 0.3 − 0.2·o.x) / (0.2·d.x − d.z).
  const double t = (0.2 + 0.3 - 0.2 * 0.5) / (0.2 * d.x() - d.z());
  const RayHit h = cast_ray(f, {0.5, 1.0, 0.2}, d, 8.0);
  ASSERT_TRUE(h.hit);
  EXPECT_NEAR(h.range_m, t, 1e-6);
}

TEST(CastRay, HorizontalRayHitsAStepFaceHalfARasterBeforeTheEdge) {
  // Nodes at x ≥ 2 are 0.5 m high: the bilinear face rises linearly over [2 − res, 2], so
  // z = 0.25 is met at x = 2 − res/2.
  const HeightField f =
      make_field(51, 201, kRes, [](double x, double) { return x >= 2.0 - 1e-9 ? 0.5 : 0.0; });
  const RayHit h = cast_ray(f, {0.5, 0.5, 0.25}, {1.0, 0.0, 0.0}, 8.0);
  ASSERT_TRUE(h.hit);
  EXPECT_NEAR(h.range_m, 2.0 - kRes / 2 - 0.5, 1e-6);
  EXPECT_LT(h.normal.x(), -0.99);  // the face looks back at the sensor
}

TEST(CastRay, RayAboveEverythingOrBeyondMaxRangeOrLeavingTheFieldMisses) {
  const HeightField f = make_field(51, 201, kRes, [](double x, double) { return x >= 2.0 ? 0.5 : 0.0; });
  EXPECT_FALSE(cast_ray(f, {0.5, 0.5, 0.6}, {1.0, 0.0, 0.0}, 8.0).hit);    // passes over the step
  EXPECT_FALSE(cast_ray(f, {0.5, 0.5, 0.25}, {1.0, 0.0, 0.0}, 1.0).hit);   // step at 1.49 m > 1 m
  EXPECT_FALSE(cast_ray(f, {0.5, 0.5, 0.25}, {-1.0, 0.0, 0.0}, 8.0).hit);  // leaves the field
  EXPECT_FALSE(cast_ray(f, {0.5, 0.5, 0.25}, {0.0, 0.0, 1.0}, 8.0).hit);   // looks up
}

TEST(CastRay, VerticalRayHitsTheSurfaceBelowIt) {
  const HeightField f = make_field(51, 51, kRes, [](double x, double y) { return 0.1 * x + 0.2 * y; });
  const RayHit h = cast_ray(f, {0.3, 0.4, 2.0}, {0.0, 0.0, -1.0}, 8.0);
  ASSERT_TRUE(h.hit);
  EXPECT_NEAR(h.range_m, 2.0 - (0.03 + 0.08), 1e-6);
}

TEST(CastRay, SkipBlocksFindTheSameHitAsAPlainFineMarch) {
  // Smooth uneven terrain (waves of 5 cm, 0.3–0.7 m long) plus a few boxes: blocks of
  // 16 cells (one super-block) and of 3 cells (many super-blocks of 9 × 9 cells) must find
  // the same first hit as blocks of 1 cell, and all the hit of a brute-force march of 0.1 mm.
  auto h = [](double x, double y) {
    double z = 0.05 * std::sin(9.0 * x + 1.0) * std::cos(13.0 * y) + 0.03 * std::sin(17.0 * (x + y));
    if (x > 1.0 && x < 1.4 && y > 0.6 && y < 1.1) z = 0.35;
    if (x > 2.2 && x < 2.3 && y > 0.2 && y < 2.0) z = 0.2;
    return z;
  };
  const HeightField coarse = make_field(120, 160, kRes, h, 0.4f, 16);
  const HeightField fine = make_field(120, 160, kRes, h, 0.4f, 1);
  const HeightField medium = make_field(120, 160, kRes, h, 0.4f, 3);
  std::mt19937 gen(7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  int hits = 0;
  for (int k = 0; k < 150; ++k) {
    const Eigen::Vector3d o(0.2 + 2.8 * u(gen), 0.2 + 2.0 * u(gen), 0.4 + 0.4 * u(gen));
    const double az = 2 * kPi * u(gen), el = -(0.25 + 0.8 * u(gen));
    const Eigen::Vector3d d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
    const RayHit a = cast_ray(coarse, o, d, 8.0), b = cast_ray(fine, o, d, 8.0);
    const RayHit m = cast_ray(medium, o, d, 8.0);
    double t_bf = -1.0;
    for (double t = 0.0; t < 8.0; t += 1e-4) {
      const Eigen::Vector3d p = o + t * d;
      const double z = coarse.height(p.x(), p.y());
      if (std::isnan(z)) break;
      if (p.z() <= z) {
        t_bf = t;
        break;
      }
    }
    ASSERT_EQ(a.hit, b.hit) << "ray " << k;
    ASSERT_EQ(a.hit, m.hit) << "ray " << k;
    ASSERT_EQ(a.hit, t_bf >= 0.0) << "ray " << k;
    if (!a.hit) continue;
    ++hits;
    EXPECT_NEAR(a.range_m, b.range_m, 1e-6) << "ray " << k;
    EXPECT_NEAR(a.range_m, m.range_m, 1e-6) << "ray " << k;
    EXPECT_NEAR(a.range_m, t_bf, 1.5e-4) << "ray " << k;  // the march overshoots < 0.1 mm
  }
  EXPECT_GT(hits, 75);  // most rays meet the terrain inside the field
}

TEST(CastBeam, SingleRayFootprintEqualsTheRayWithIncidenceRemission) {
  const HeightField f = make_field(101, 301, kRes, [](double, double) { return 0.0; }, 0.6f);
  BeamParams p;
  p.footprint_rays = 1;
  const double a = 30.0 * kPi / 180.0;  // incidence angle 60° from the normal
  const Eigen::Vector3d d(std::cos(a), 0.0, -std::sin(a));
  const BeamReturn b = cast_beam(f, {1.0, 1.0, 1.0}, d, {0, 1, 0}, d.cross(Eigen::Vector3d(0, 1, 0)), p);
  ASSERT_TRUE(b.echo);
  EXPECT_NEAR(b.range_m, 1.0 / std::sin(a), 1e-6);
  EXPECT_NEAR(b.remission, 0.6 * std::pow(std::cos(kPi / 3), p.incidence_exponent), 1e-6);
  EXPECT_FALSE(b.mixed);
}

TEST(CastBeam, FootprintOnFlatGroundAtGrazingIncidenceIsNotAMixedPixel) {
  const HeightField f = make_field(101, 501, kRes, [](double, double) { return 0.0; });
  BeamParams p;
  p.footprint_rays = 9;
  const double a = 5.0 * kPi / 180.0;  // 5° grazing: the sub-ray ranges spread by ~10 cm
  const Eigen::Vector3d d(std::cos(a), 0.0, -std::sin(a));
  const Eigen::Vector3d u(0, 1, 0), v = d.cross(u);
  const BeamReturn b = cast_beam(f, {0.5, 1.0, 0.5}, d, u, v, p);
  ASSERT_TRUE(b.echo);
  EXPECT_FALSE(b.mixed);
  EXPECT_NEAR(b.range_m, 0.5 / std::sin(a), 0.01);
}

TEST(CastBeam, SpotSplitOverADepthEdgeGivesAMixedPixelBetweenTheSurfaces) {
  // A wall at x = 2 (1 m high) for y < 1, open ground to x = 4 behind it for y ≥ 1; a
  // horizontal beam at z = 0.3 aimed along the wall's edge (y = 1 + half a raster, where
  // the bilinear wall edge is half-way up).
  const HeightField f = make_field(101, 301, kRes, [](double x, double y) {
    if (x >= 2.0 && x < 2.2 && y < 1.0 - 1e-9) return 1.0;
    if (x >= 4.0) return 1.0;
    return 0.0;
  });
  BeamParams p;
  p.footprint_rays = 5;
  p.divergence_rad = 0.02;  // a wide beam, so the spot spans the edge at 2 m
  const Eigen::Vector3d d(1, 0, 0), u(0, 1, 0), v(0, 0, 1);
  const Eigen::Vector3d o(0.5, 1.0 - 0.01, 0.3);
  const BeamReturn near_only = cast_beam(f, {0.5, 0.5, 0.3}, d, u, v, p);
  const BeamReturn far_only = cast_beam(f, {0.5, 1.5, 0.3}, d, u, v, p);
  const BeamReturn b = cast_beam(f, o, d, u, v, p);
  ASSERT_TRUE(near_only.echo && far_only.echo && b.echo);
  EXPECT_FALSE(near_only.mixed);
  EXPECT_FALSE(far_only.mixed);
  EXPECT_TRUE(b.mixed);
  EXPECT_GT(b.range_m, near_only.range_m + 0.2);
  EXPECT_LT(b.range_m, far_only.range_m - 0.2);
  EXPECT_GT(b.gap_m, 1.5);
  // Both surfaces face the beam head-on with material 0.5: each reads 0.5; the split spot
  // (gap beyond saturation) reads far more.
  // (The sub-rays are 0.4° off the normal: cos^γ differs from 1 by < 1e-4.)
  EXPECT_NEAR(near_only.remission, 0.5, 1e-4);
  EXPECT_NEAR(far_only.remission, 0.5, 1e-4);
  EXPECT_GT(b.remission, 0.8);
}

TEST(CastBeam, DarkSurfaceBelowTheEchoThresholdIsNoEcho) {
  const HeightField f = make_field(51, 201, kRes, [](double, double) { return 0.0; }, 0.01f);
  BeamParams p;
  const Eigen::Vector3d d = Eigen::Vector3d(1, 0, -1).normalized();
  EXPECT_FALSE(cast_beam(f, {0.5, 0.5, 0.5}, d, {0, 1, 0}, d.cross(Eigen::Vector3d(0, 1, 0)), p).echo);
}

TEST(CastScan, FlatGroundReturnsLieOnTheGroundThroughTheSensorModel) {
  const HeightField f = make_field(1001, 1001, kRes, [](double, double) { return 0.0; });
  MountParams mount;
  Pose pose{10.0, 10.0, 0.0975, 0.0, 0.0, 0.3};
  std::vector<double> bearings;
  for (int i = 0; i < 181; ++i) bearings.push_back((i - 90) * kPi / 180.0);
  BeamParams p;
  p.footprint_rays = 1;
  const ScanReturns s = cast_scan(f, pose, pose, mount, bearings, p);
  int echoes = 0;
  for (size_t i = 0; i < bearings.size(); ++i) {
    if (!s.echo[i]) continue;
    ++echoes;
    const Eigen::Vector3d q = beam_point(pose, mount, s.range_m[i], bearings[i]);
    EXPECT_NEAR(q.z(), 0.0, 1e-6) << "beam " << i;
  }
  // Receiver height above the ground: 0.0975 + 0.30 + 0.06·cos 10°; the beam at bearing β
  // descends at sin(10°)·cos β per metre, so it meets the ground within 8.3 m only for
  // |β| < acos(h / (8.3·sin 10°)) ≈ 74°.
  const double h = 0.0975 + 0.30 + 0.06 * std::cos(deg2rad(10));
  const int want =
      2 * static_cast<int>(std::floor(rad2deg(std::acos(h / (8.3 * std::sin(deg2rad(10))))))) + 1;
  EXPECT_EQ(echoes, want);
  const double l0 = h / std::sin(deg2rad(10));
  EXPECT_NEAR(s.range_m[90], l0, 1e-6);
}

TEST(CastScan, SkewedScanInterpolatesThePoseAcrossTheBeams) {
  const HeightField f = make_field(401, 501, kRes, [](double, double) { return 0.0; });
  MountParams mount;
  const Pose first{3.0, 4.0, 0.0975, 0.0, 0.0, 0.0};
  const Pose last{3.0, 4.0, 0.0975, 0.0, deg2rad(4), 0.0};
  std::vector<double> bearings{0.0, 0.0, 0.0};
  BeamParams p;
  p.footprint_rays = 1;
  const ScanReturns s = cast_scan(f, first, last, mount, bearings, p);
  Pose mid = first;
  mid.pitch = deg2rad(2);
  for (int i = 0; i < 3; ++i) ASSERT_TRUE(s.echo[i]);
  EXPECT_NEAR(beam_point(first, mount, s.range_m[0], 0.0).z(), 0.0, 1e-6);
  EXPECT_NEAR(beam_point(mid, mount, s.range_m[1], 0.0).z(), 0.0, 1e-6);
  EXPECT_NEAR(beam_point(last, mount, s.range_m[2], 0.0).z(), 0.0, 1e-6);
  EXPECT_GT(s.range_m[0], s.range_m[2]);  // nose down brings the ground closer
}

// --- the optimised walk against the former one -----------------------------------------

namespace former {

// The ray caster as it was before its walk was optimised (per-cell maxima, the one-ended
// height test, cells passed in two loops below a block's top, library-free floor and
// round): the optimised one must give the same hits to the last bit.
constexpr double kInf = std::numeric_limits<double>::infinity();

// The x–y part of a ray, with its reciprocals precomputed for the grid walks.
struct RayXY {
  double ox, oy, dx, dy, idx, idy;  // origin, direction, 1/direction (∞ when 0)
  int sx, sy;                       // step signs
};

// Amanatides–Woo walk over a grid of square cells of side `size` (nc × nr of them, the
// first at the origin) along o + t·d for t in [ta, tb]. visit(i, j, t_in, t_out) is
// called for every cell crossed, in order, until it returns true; returns whether it did.
template <typename Visit>
bool walk_grid(const RayXY& ray, double size, int nc, int nr, double ta, double tb, Visit&& visit) {
  // The cell holding the middle of the first (tiny) piece of the segment: robust when the
  // segment starts exactly on a cell boundary.
  const double tm = ta + 0.5 * std::min(tb - ta, 1e-9);
  const double inv = 1.0 / size;
  int i = std::clamp(static_cast<int>(std::floor((ray.ox + tm * ray.dx) * inv)), 0, nc - 1);
  int j = std::clamp(static_cast<int>(std::floor((ray.oy + tm * ray.dy) * inv)), 0, nr - 1);
  double tmx =
      ray.sx > 0 ? ((i + 1) * size - ray.ox) * ray.idx : (ray.sx < 0 ? (i * size - ray.ox) * ray.idx : kInf);
  double tmy =
      ray.sy > 0 ? ((j + 1) * size - ray.oy) * ray.idy : (ray.sy < 0 ? (j * size - ray.oy) * ray.idy : kInf);
  const double tdx = ray.sx != 0 ? size * std::abs(ray.idx) : kInf;
  const double tdy = ray.sy != 0 ? size * std::abs(ray.idy) : kInf;
  double t = ta;
  for (;;) {
    const double tn = std::max(t, std::min(std::min(tmx, tmy), tb));
    if (visit(i, j, t, tn)) return true;
    if (tn >= tb) return false;
    if (tmx < tmy) {
      i += ray.sx;
      t = tmx;
      tmx += tdx;
    } else {
      j += ray.sy;
      t = tmy;
      tmy += tdy;
    }
    if (i < 0 || j < 0 || i >= nc || j >= nr) return false;
  }
}

// First s in [0, len] where g(s) = a·s² + b·s + c ≤ 0, given g(0) = c > 0; −1 if none.
double first_root(double a, double b, double c, double len) {
  const double scale = std::abs(b) + std::abs(a) * len + c;
  if (std::abs(a) * len * len <= 1e-12 * scale) {  // linear
    if (b >= 0.0) return -1.0;
    const double s = -c / b;
    return s <= len ? s : -1.0;
  }
  const double disc = b * b - 4.0 * a * c;
  if (disc < 0.0) return -1.0;  // g keeps the sign of g(0) > 0
  // Numerically stable roots of the quadratic.
  const double q = -0.5 * (b + std::copysign(std::sqrt(disc), b));
  double r1 = q / a, r2 = (q != 0.0) ? c / q : r1;
  if (r1 > r2) std::swap(r1, r2);
  if (r1 >= 0.0 && r1 <= len) return r1;
  if (r2 >= 0.0 && r2 <= len) return r2;
  return -1.0;
}

RayHit cast_ray_former(const HeightField& field, const std::vector<float>& material,
                       const Eigen::Vector3d& origin, const Eigen::Vector3d& direction, double max_range_m) {
  RayHit out;
  const double norm = direction.norm();
  if (!(norm > 0.0) || !std::isfinite(norm)) {
    throw std::invalid_argument("cast_ray: direction must be finite and non-zero");
  }
  const Eigen::Vector3d d = direction / norm;
  const Eigen::Vector3d& o = origin;
  if (!o.allFinite() || !(max_range_m > 0.0)) return out;

  // Clip to the field's x-y rectangle (slab method).
  double t0 = 0.0, t1 = max_range_m;
  const double lo[2] = {0.0, 0.0};
  const double hi[2] = {field.extent_x_m(), field.extent_y_m()};
  for (int k = 0; k < 2; ++k) {
    if (std::abs(d[k]) < 1e-15) {
      if (o[k] < lo[k] || o[k] > hi[k]) return out;
    } else {
      double ta = (lo[k] - o[k]) / d[k], tb = (hi[k] - o[k]) / d[k];
      if (ta > tb) std::swap(ta, tb);
      t0 = std::max(t0, ta);
      t1 = std::min(t1, tb);
    }
  }
  // Clip to the slab of heights the ray can meet.
  const double zmin = field.min_height_m() - 1e-6, zmax = field.max_height_m() + 1e-6;
  if (d.z() > 0.0) {
    if (o.z() > zmax) return out;
    t1 = std::min(t1, (zmax - o.z()) / d.z());
  } else if (d.z() < 0.0) {
    t1 = std::min(t1, (zmin - o.z()) / d.z());
    if (o.z() > zmax) t0 = std::max(t0, (zmax - o.z()) / d.z());
  } else if (o.z() > zmax) {
    return out;
  }
  if (!(t0 <= t1)) return out;

  const double res = field.resolution_m();
  const double inv_res = 1.0 / res;
  auto below = [&](double ta, double tb, double top) {
    return std::min(o.z() + ta * d.z(), o.z() + tb * d.z()) <= top + 1e-9;
  };

  // Exact intersection with one bilinear cell over [ta, tb]: with p = o + ta·d and s = t − ta,
  // the local coordinates fx = p.x/res − c + s·d.x/res (likewise fy) make
  // g(s) = z(s) − h(fx, fy) a quadratic in s.
  auto hit_cell = [&](int c, int r, double ta, double tb) {
    const double h00 = field.node_height(r, c), h01 = field.node_height(r, c + 1);
    const double h10 = field.node_height(r + 1, c), h11 = field.node_height(r + 1, c + 1);
    if (!below(ta, tb, std::max(std::max(h00, h01), std::max(h10, h11)))) return false;
    const double za = o.z() + ta * d.z();
    const double px = (o.x() + ta * d.x()) * inv_res - c, py = (o.y() + ta * d.y()) * inv_res - r;
    const double qx = d.x() * inv_res, qy = d.y() * inv_res;
    const double a1 = h01 - h00, a2 = h10 - h00, a3 = h11 - h10 - h01 + h00;
    const double a = -a3 * qx * qy;
    const double b = d.z() - a1 * qx - a2 * qy - a3 * (px * qy + py * qx);
    const double cc = za - (h00 + a1 * px + a2 * py + a3 * px * py);
    double t_hit;
    if (cc <= 0.0) {
      t_hit = ta;  // already at or below the surface where the ray enters the cell
    } else {
      const double len = tb - ta;
      double s = first_root(a, b, cc, len);
      if (s < 0.0) {
        if (a * len * len + b * len + cc > 0.0) return false;
        s = len;  // rounding left the crossing at the far edge
      }
      t_hit = ta + s;
    }
    out.hit = true;
    out.range_m = t_hit;
    out.point = o + t_hit * d;
    out.normal = field.normal(out.point.x(), out.point.y());
    {  // nearest node's material, as the former HeightField::reflectivity (std::lround)
      const double x = out.point.x(), y = out.point.y();
      if (!(x >= 0.0 && y >= 0.0 && x <= field.extent_x_m() && y <= field.extent_y_m())) {
        out.reflectivity = 0.0;
      } else {
        const int c = std::min(static_cast<int>(std::lround(x / res)), field.cols() - 1);
        const int r = std::min(static_cast<int>(std::lround(y / res)), field.rows() - 1);
        out.reflectivity = material[static_cast<size_t>(r) * field.cols() + c];
      }
    }
    return true;
  };

  // Super-blocks → blocks → cells, each level entered only where the ray is low enough.
  RayXY ray;
  ray.ox = o.x();
  ray.oy = o.y();
  ray.dx = d.x();
  ray.dy = d.y();
  ray.sx = d.x() > 0.0 ? 1 : (d.x() < 0.0 ? -1 : 0);
  ray.sy = d.y() > 0.0 ? 1 : (d.y() < 0.0 ? -1 : 0);
  ray.idx = ray.sx != 0 ? 1.0 / d.x() : kInf;
  ray.idy = ray.sy != 0 ? 1.0 / d.y() : kInf;
  const int b = field.block_cells();
  auto visit_block = [&](int bc, int br, double ta, double tb) {
    if (!below(ta, tb, field.block_max(br, bc))) return false;
    return walk_grid(ray, res, field.cols() - 1, field.rows() - 1, ta, tb, hit_cell);
  };
  auto visit_super = [&](int sc, int sr, double ta, double tb) {
    if (!below(ta, tb, field.super_max(sr, sc))) return false;
    return walk_grid(ray, b * res, field.block_cols(), field.block_rows(), ta, tb, visit_block);
  };
  walk_grid(ray, b * b * res, field.super_cols(), field.super_rows(), t0, t1, visit_super);
  return out;
}

}  // namespace former

TEST(CastRay, OptimisedWalkGivesBitIdenticalHitsToTheFormerWalk) {
  // Rough terrain with curbs, boxes and a wall, random material per node; rays from above,
  // from below the surface, grazing, ascending, vertical and along the axes; several block
  // sizes. Every hit must agree with the former walk exactly.
  std::mt19937 gen(11);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::normal_distribution<double> n(0.0, 1.0);
  const int rows = 140, cols = 190;
  std::vector<float> heights(static_cast<size_t>(rows) * cols), material(heights.size());
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < cols; ++c) {
      const double x = c * kRes, y = r * kRes;
      double z = 0.003 * n(gen) + (y > 1.2 ? 0.12 : 0.0) + (y > 2.2 ? 0.12 : 0.0);
      if (x > 1.0 && x < 1.3 && y > 0.4 && y < 0.8) z = 0.4;
      if (x > 3.6) z = 1.2;
      heights[static_cast<size_t>(r) * cols + c] = static_cast<float>(z);
      material[static_cast<size_t>(r) * cols + c] = static_cast<float>(u(gen));
    }
  }
  int hits = 0, rays = 0;
  for (int block : {1, 3, 8, 16}) {
    const HeightField f(rows, cols, kRes, heights, material, block);
    for (int k = 0; k < 4000; ++k) {
      Eigen::Vector3d o(-0.3 + 4.3 * u(gen), -0.3 + 3.4 * u(gen), 0.05 + 0.6 * u(gen));
      const double az = 2 * kPi * u(gen);
      double el;
      switch (k % 8) {
        case 0: el = -1e-4 * u(gen); break;  // grazing
        case 1: el = 0.3 * u(gen); break;    // ascending
        case 2: el = -kPi / 2; break;        // vertical
        case 3:
          el = -0.02 - 0.1 * u(gen);
          o.z() = 0.01 + 0.03 * u(gen);
          break;  // low
        default: el = -(0.05 + 0.8 * u(gen));
      }
      Eigen::Vector3d d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
      if (k % 16 == 4) d.x() = 0.0;  // along the axes
      if (k % 16 == 5) d.y() = 0.0;
      if (d.norm() == 0.0) continue;
      const RayHit a = cast_ray(f, o, d, 8.3);
      const RayHit b = former::cast_ray_former(f, material, o, d, 8.3);
      ++rays;
      ASSERT_EQ(a.hit, b.hit) << "block " << block << " ray " << k;
      if (!a.hit) continue;
      ++hits;
      ASSERT_EQ(a.range_m, b.range_m) << "block " << block << " ray " << k;
      ASSERT_EQ(a.point, b.point) << "block " << block << " ray " << k;
      ASSERT_EQ(a.normal, b.normal) << "block " << block << " ray " << k;
      ASSERT_EQ(a.reflectivity, b.reflectivity) << "block " << block << " ray " << k;
    }
  }
  EXPECT_GT(hits, rays / 2);
  EXPECT_LT(hits, rays);
}

TEST(HeightField, CellMaximaAreTheHighestOfTheFourNodes) {
  std::mt19937 gen(3);
  std::normal_distribution<double> n(0.0, 0.1);
  const HeightField f = make_field(23, 31, kRes, [&](double, double) { return n(gen); }, 0.5f, 4);
  for (int r = 0; r + 1 < f.rows(); ++r)
    for (int c = 0; c + 1 < f.cols(); ++c)
      EXPECT_EQ(f.cell_max(r, c), std::max({f.node_height(r, c), f.node_height(r, c + 1),
                                            f.node_height(r + 1, c), f.node_height(r + 1, c + 1)}));
}
