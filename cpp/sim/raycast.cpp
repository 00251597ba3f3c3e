#include "ptinav/sim/raycast.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace ptinav::sim {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// Sub-ray pattern of a beam footprint, in units of the spot radius: the centre and a
// ring at 1/√2 of the radius (the rms radius of a uniform disc). Weights follow a
// Gaussian beam whose 1/e² radius is the spot radius: w(ρ) = exp(−2ρ²).
struct SubRay {
  double a, b, weight;
};

struct Pattern {
  std::array<SubRay, 9> rays;
  int n = 0;
};

// floor(v) and round-half-away-from-zero(v) as ints, for |v| < 2³¹: exactly what
// static_cast<int>(std::floor(v)) and std::lround(v) give there, without a library call
// (v − trunc(v) is exact in floating point).
inline int floor_int(double v) {
  const int k = static_cast<int>(v);
  return k > v ? k - 1 : k;
}
inline int round_nonneg_int(double v) {  // v ≥ 0
  const int k = static_cast<int>(v);
  return v - k >= 0.5 ? k + 1 : k;
}

Pattern footprint_pattern(int n) {
  const double rho = 1.0 / std::sqrt(2.0);
  const double w_ring = std::exp(-2.0 * rho * rho);
  const double e = rho / std::sqrt(2.0);
  Pattern p;
  p.rays[p.n++] = {0.0, 0.0, 1.0};
  if (n >= 5) {
    p.rays[p.n++] = {rho, 0.0, w_ring};
    p.rays[p.n++] = {-rho, 0.0, w_ring};
    p.rays[p.n++] = {0.0, rho, w_ring};
    p.rays[p.n++] = {0.0, -rho, w_ring};
  }
  if (n >= 9) {
    p.rays[p.n++] = {e, e, w_ring};
    p.rays[p.n++] = {e, -e, w_ring};
    p.rays[p.n++] = {-e, e, w_ring};
    p.rays[p.n++] = {-e, -e, w_ring};
  }
  return p;
}

}  // namespace

HeightField::HeightField(int rows, int cols, double resolution_m, std::vector<float> heights_m,
                         std::vector<float> reflectivity, int block_cells)
    : rows_(rows), cols_(cols), res_(resolution_m), block_(block_cells) {
  if (rows < 2 || cols < 2) throw std::invalid_argument("HeightField: rows and cols must be >= 2");
  if (!(resolution_m > 0.0) || !std::isfinite(resolution_m)) {
    throw std::invalid_argument("HeightField: resolution_m must be finite and > 0");
  }
  const size_t n = static_cast<size_t>(rows) * static_cast<size_t>(cols);
  if (heights_m.size() != n) throw std::invalid_argument("HeightField: heights_m must hold rows*cols values");
  if (reflectivity.size() != n) {
    throw std::invalid_argument("HeightField: reflectivity must hold rows*cols values");
  }
  if (block_cells < 1) throw std::invalid_argument("HeightField: block_cells must be >= 1");
  min_h_ = kInf;
  max_h_ = -kInf;
  for (float v : heights_m) {
    if (!std::isfinite(v)) throw std::invalid_argument("HeightField: heights_m must be finite");
    min_h_ = std::min(min_h_, static_cast<double>(v));
    max_h_ = std::max(max_h_, static_cast<double>(v));
  }
  for (float v : reflectivity) {
    if (!(v >= 0.0f && v <= 1.0f)) {
      throw std::invalid_argument("HeightField: reflectivity must lie in [0, 1]");
    }
  }
  // Each node's height and material side by side: a hit reads both from one cache line.
  nodes_.resize(2 * n);
  for (size_t k = 0; k < n; ++k) {
    nodes_[2 * k] = heights_m[k];
    nodes_[2 * k + 1] = reflectivity[k];
  }
  std::vector<float>().swap(heights_m);
  std::vector<float>().swap(reflectivity);
  // Block (br, bc) covers cells [bc·B, (bc+1)·B) × [br·B, (br+1)·B), hence the nodes up
  // to and including index (bc+1)·B: the bilinear surface of a cell never exceeds its
  // four nodes, so a ray above a block's highest node cannot hit inside the block.
  level_size_[0] = res_;
  level_size_[1] = block_ * res_;
  level_size_[2] = block_ * block_ * res_;
  for (int k = 0; k < 3; ++k) level_inv_[k] = 1.0 / level_size_[k];
  const int cells_x = cols_ - 1, cells_y = rows_ - 1;
  cell_max_.resize(static_cast<size_t>(cells_y) * cells_x);
  for (int r = 0; r < cells_y; ++r) {
    const float* row0 = &nodes_[2 * static_cast<size_t>(r) * cols_];
    const float* row1 = row0 + 2 * static_cast<size_t>(cols_);
    float* out = &cell_max_[static_cast<size_t>(r) * cells_x];
    for (int c = 0; c < cells_x; ++c) {
      out[c] = std::max(std::max(row0[2 * c], row0[2 * c + 2]), std::max(row1[2 * c], row1[2 * c + 2]));
    }
  }
  block_cols_ = (cells_x + block_ - 1) / block_;
  block_rows_ = (cells_y + block_ - 1) / block_;
  block_max_.assign(static_cast<size_t>(block_rows_) * block_cols_, -std::numeric_limits<float>::max());
  for (int br = 0; br < block_rows_; ++br) {
    const int r0 = br * block_, r1 = std::min((br + 1) * block_, rows_ - 1);
    for (int bc = 0; bc < block_cols_; ++bc) {
      const int c0 = bc * block_, c1 = std::min((bc + 1) * block_, cols_ - 1);
      float m = -std::numeric_limits<float>::max();
      for (int r = r0; r <= r1; ++r) {
        const float* row = &nodes_[2 * static_cast<size_t>(r) * cols_];
        for (int c = c0; c <= c1; ++c) m = std::max(m, row[2 * c]);
      }
      block_max_[static_cast<size_t>(br) * block_cols_ + bc] = m;
    }
  }
  super_cols_ = (block_cols_ + block_ - 1) / block_;
  super_rows_ = (block_rows_ + block_ - 1) / block_;
  super_max_.assign(static_cast<size_t>(super_rows_) * super_cols_, -std::numeric_limits<float>::max());
  for (int br = 0; br < block_rows_; ++br) {
    for (int bc = 0; bc < block_cols_; ++bc) {
      float& m = super_max_[static_cast<size_t>(br / block_) * super_cols_ + bc / block_];
      m = std::max(m, block_max_[static_cast<size_t>(br) * block_cols_ + bc]);
    }
  }
}

double HeightField::height_clamped(double x, double y) const {
  double fx = std::clamp(x / res_, 0.0, static_cast<double>(cols_ - 1));
  double fy = std::clamp(y / res_, 0.0, static_cast<double>(rows_ - 1));
  int c = std::min(static_cast<int>(fx), cols_ - 2);
  int r = std::min(static_cast<int>(fy), rows_ - 2);
  fx -= c;
  fy -= r;
  const double h00 = node_height(r, c), h01 = node_height(r, c + 1);
  const double h10 = node_height(r + 1, c), h11 = node_height(r + 1, c + 1);
  return (1.0 - fy) * ((1.0 - fx) * h00 + fx * h01) + fy * ((1.0 - fx) * h10 + fx * h11);
}

double HeightField::height(double x, double y) const {
  if (!(x >= 0.0 && y >= 0.0 && x <= extent_x_m() && y <= extent_y_m())) {
    return std::numeric_limits<double>::quiet_NaN();
  }
  return height_clamped(x, y);
}

Eigen::Vector3d HeightField::normal(double x, double y) const {
  if (!(x >= 0.0 && y >= 0.0 && x <= extent_x_m() && y <= extent_y_m())) {
    return Eigen::Vector3d::UnitZ();
  }
  double fx = x / res_, fy = y / res_;
  int c = std::min(static_cast<int>(fx), cols_ - 2);
  int r = std::min(static_cast<int>(fy), rows_ - 2);
  fx -= c;
  fy -= r;
  const double h00 = node_height(r, c), h01 = node_height(r, c + 1);
  const double h10 = node_height(r + 1, c), h11 = node_height(r + 1, c + 1);
  // Gradient of the bilinear patch.
  const double dhdx = ((1.0 - fy) * (h01 - h00) + fy * (h11 - h10)) / res_;
  const double dhdy = ((1.0 - fx) * (h10 - h00) + fx * (h11 - h01)) / res_;
  return Eigen::Vector3d(-dhdx, -dhdy, 1.0).normalized();
}

void HeightField::surface(double x, double y, Eigen::Vector3d& normal, double& reflectivity) const {
  if (!(x >= 0.0 && y >= 0.0 && x <= extent_x_m() && y <= extent_y_m())) {
    normal = Eigen::Vector3d::UnitZ();
    reflectivity = 0.0;
    return;
  }
  const double qx = x / res_, qy = y / res_;
  // The normal, as normal().
  const int c = std::min(static_cast<int>(qx), cols_ - 2);
  const int r = std::min(static_cast<int>(qy), rows_ - 2);
  const double fx = qx - c, fy = qy - r;
  const double h00 = node_height(r, c), h01 = node_height(r, c + 1);
  const double h10 = node_height(r + 1, c), h11 = node_height(r + 1, c + 1);
  const double dhdx = ((1.0 - fy) * (h01 - h00) + fy * (h11 - h10)) / res_;
  const double dhdy = ((1.0 - fx) * (h10 - h00) + fx * (h11 - h01)) / res_;
  normal = Eigen::Vector3d(-dhdx, -dhdy, 1.0).normalized();
  // The material, as reflectivity().
  const int cn = std::min(round_nonneg_int(qx), cols_ - 1);
  const int rn = std::min(round_nonneg_int(qy), rows_ - 1);
  reflectivity = nodes_[2 * (static_cast<size_t>(rn) * cols_ + cn) + 1];
}

double HeightField::reflectivity(double x, double y) const {
  if (!(x >= 0.0 && y >= 0.0 && x <= extent_x_m() && y <= extent_y_m())) return 0.0;
  const int c = std::min(round_nonneg_int(x / res_), cols_ - 1);
  const int r = std::min(round_nonneg_int(y / res_), rows_ - 1);
  return nodes_[2 * (static_cast<size_t>(r) * cols_ + c) + 1];
}

namespace {

// The x–y part of a ray, with its reciprocals precomputed for the grid walks.
struct RayXY {
  double ox, oy, dx, dy, idx, idy;  // origin, direction, 1/direction (∞ when 0)
  int sx, sy;                       // step signs
};

// One level of the walk: square cells of side `size` (nc × nr of them, the first at the
// origin), with what a ray needs to cross them precomputed once per ray.
struct Level {
  double size, inv;  // side [m] and its reciprocal
  double tdx, tdy;   // ray parameter between two x (y) cell boundaries (∞ when parallel)
  int nc, nr;
};

Level make_level(const RayXY& ray, double size, double inv, int nc, int nr) {
  Level l;
  l.size = size;
  l.inv = inv;
  l.tdx = ray.sx != 0 ? size * std::abs(ray.idx) : kInf;
  l.tdy = ray.sy != 0 ? size * std::abs(ray.idy) : kInf;
  l.nc = nc;
  l.nr = nr;
  return l;
}

// Amanatides–Woo walk over one level's grid along o + t·d for t in [ta, tb].
// visit(i, j, t_in, t_out) is called for every cell crossed, in order, until it returns
// true; returns whether it did.
//
// Cells that end by t_skip are passed without a visit: the caller guarantees that their
// visit would return false (the ray is still above everything in them). The walk takes
// cell boundaries in increasing order of their ray parameter, x and y boundaries each
// found by repeated addition; so passing the cells that end by t_skip means taking every
// x boundary and every y boundary up to t_skip, which two short loops do. The state
// after them (cell, next boundaries, entry parameter) is exactly the one of the full walk,
// so every later visit gets the same t_in and t_out, bit for bit.
//
// The step to the next cell is written without branches (it is a coin toss for the
// branch predictor); its arithmetic is that of the plain loop.
template <typename Visit>
bool walk_grid(const RayXY& ray, const Level& lv, double ta, double tb, double t_skip, Visit&& visit) {
  // The cell holding the middle of the first (tiny) piece of the segment: robust when the
  // segment starts exactly on a cell boundary.
  const double tm = ta + 0.5 * std::min(tb - ta, 1e-9);
  const double size = lv.size;
  const int nc = lv.nc, nr = lv.nr;
  int i = std::clamp(floor_int((ray.ox + tm * ray.dx) * lv.inv), 0, nc - 1);
  int j = std::clamp(floor_int((ray.oy + tm * ray.dy) * lv.inv), 0, nr - 1);
  double tmx =
      ray.sx > 0 ? ((i + 1) * size - ray.ox) * ray.idx : (ray.sx < 0 ? (i * size - ray.ox) * ray.idx : kInf);
  double tmy =
      ray.sy > 0 ? ((j + 1) * size - ray.oy) * ray.idy : (ray.sy < 0 ? (j * size - ray.oy) * ray.idy : kInf);
  const double tdx = lv.tdx, tdy = lv.tdy;
  double t = ta;
  if (t_skip > ta) {
    if (t_skip >= tb) return false;  // every cell ends by t_skip
    double last = -kInf;             // the largest boundary taken
    while (tmx <= t_skip) {
      last = tmx;
      tmx += tdx;
      i += ray.sx;
    }
    while (tmy <= t_skip) {
      last = std::max(last, tmy);
      tmy += tdy;
      j += ray.sy;
    }
    if (last != -kInf) t = last;
    if (static_cast<unsigned>(i) >= static_cast<unsigned>(nc) ||
        static_cast<unsigned>(j) >= static_cast<unsigned>(nr)) {
      return false;  // the ray left the grid before t_skip
    }
  }
  for (;;) {
    const double tn = std::max(t, std::min(std::min(tmx, tmy), tb));
    if (visit(i, j, t, tn)) return true;
    if (tn >= tb) return false;
    const bool step_x = tmx < tmy;
    const double tmx_next = tmx + tdx, tmy_next = tmy + tdy;
    t = step_x ? tmx : tmy;
    i += step_x ? ray.sx : 0;
    j += step_x ? 0 : ray.sy;
    tmx = step_x ? tmx_next : tmx;
    tmy = step_x ? tmy : tmy_next;
    if (static_cast<unsigned>(i) >= static_cast<unsigned>(nc) ||
        static_cast<unsigned>(j) >= static_cast<unsigned>(nr)) {
      return false;
    }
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

}  // namespace

RayHit cast_ray(const HeightField& field, const Eigen::Vector3d& origin, const Eigen::Vector3d& direction,
                double max_range_m) {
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

  const double inv_res = field.level_inv(0);  // 1 / res
  // Whether the ray comes within 1e-9 m of height `top` over [ta, tb]: its lowest point
  // there is at tb when it descends, at ta otherwise (z is monotonic in t, also after
  // rounding), so only that end is evaluated.
  const double oz = o.z(), dz = d.z();
  const bool descends = dz < 0.0;
  auto below = [oz, dz, descends](double ta, double tb, double top) {
    return oz + (descends ? tb : ta) * dz <= top + 1e-9;
  };
  // Up to which t a descending ray is certainly still above height `top` by more than
  // below()'s 1e-9 m, so that below(·, t, top) is false: a margin of another 1e-9 m
  // covers every rounding of the two computations (t ≲ 10 m, |d.z| ≤ 1: errors of order
  // 1e-15 m). −∞ (nothing to pass) for a ray that does not descend.
  const bool skips = dz < -1e-12;
  const double inv_dz = skips ? 1.0 / dz : 0.0;
  auto skip_until = [oz, inv_dz, skips](double top) {
    return skips ? ((top + 1e-9) + 1e-9 - oz) * inv_dz : -kInf;
  };

  // Exact intersection with one bilinear cell over [ta, tb]: with p = o + ta·d and s = t − ta,
  // the local coordinates fx = p.x/res − c + s·d.x/res (likewise fy) make
  // g(s) = z(s) − h(fx, fy) a quadratic in s.
  auto hit_cell = [&](int c, int r, double ta, double tb) {
    if (!below(ta, tb, field.cell_max(r, c))) return false;
    const double h00 = field.node_height(r, c), h01 = field.node_height(r, c + 1);
    const double h10 = field.node_height(r + 1, c), h11 = field.node_height(r + 1, c + 1);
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
    field.surface(out.point.x(), out.point.y(), out.normal, out.reflectivity);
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
  const Level cells =
      make_level(ray, field.level_size(0), field.level_inv(0), field.cols() - 1, field.rows() - 1);
  const Level blocks =
      make_level(ray, field.level_size(1), field.level_inv(1), field.block_cols(), field.block_rows());
  const Level supers =
      make_level(ray, field.level_size(2), field.level_inv(2), field.super_cols(), field.super_rows());
  auto visit_block = [&](int bc, int br, double ta, double tb) {
    if (!below(ta, tb, field.block_max(br, bc))) return false;
    return walk_grid(ray, cells, ta, tb, skip_until(field.block_max(br, bc)), hit_cell);
  };
  auto visit_super = [&](int sc, int sr, double ta, double tb) {
    if (!below(ta, tb, field.super_max(sr, sc))) return false;
    return walk_grid(ray, blocks, ta, tb, skip_until(field.super_max(sr, sc)), visit_block);
  };
  walk_grid(ray, supers, t0, t1, skip_until(field.max_height_m()), visit_super);
  return out;
}

void validate(const BeamParams& p) {
  auto bad = [](const char* field, const char* rule) {
    throw std::invalid_argument(std::string("BeamParams.") + field + ": " + rule);
  };
  if (!(p.cast_range_m > 0.0) || !std::isfinite(p.cast_range_m))
    bad("cast_range_m", "must be finite and > 0");
  if (!(p.divergence_rad >= 0.0 && p.divergence_rad < 0.1)) bad("divergence_rad", "must lie in [0, 0.1)");
  if (!(p.exit_diameter_m >= 0.0 && p.exit_diameter_m < 0.1)) bad("exit_diameter_m", "must lie in [0, 0.1)");
  if (p.footprint_rays != 1 && p.footprint_rays != 5 && p.footprint_rays != 9) {
    bad("footprint_rays", "must be 1, 5 or 9");
  }
  if (!(p.incidence_exponent >= 0.0 && p.incidence_exponent <= 4.0))
    bad("incidence_exponent", "must lie in [0, 4]");
  if (!(p.min_remission >= 0.0 && p.min_remission < 1.0)) bad("min_remission", "must lie in [0, 1)");
  if (!(p.mixed_gap_min_m > 0.0) || !std::isfinite(p.mixed_gap_min_m))
    bad("mixed_gap_min_m", "must be finite and > 0");
  if (!(p.mixed_gap_saturation_m > p.mixed_gap_min_m) || !std::isfinite(p.mixed_gap_saturation_m)) {
    bad("mixed_gap_saturation_m", "must be finite and > mixed_gap_min_m");
  }
  if (!(p.mixed_boost >= 0.0 && p.mixed_boost <= 1.0)) bad("mixed_boost", "must lie in [0, 1]");
  if (!(p.mixed_full_share > 0.0 && p.mixed_full_share <= 0.5))
    bad("mixed_full_share", "must lie in (0, 0.5]");
}

namespace {

// What every beam of a scan shares: the footprint and its spread.
struct Footprint {
  double tan_half, r_exit;
  Pattern pattern;
};

Footprint footprint(const BeamParams& params) {
  return {std::tan(0.5 * params.divergence_rad), 0.5 * params.exit_diameter_m,
          footprint_pattern(params.footprint_rays)};
}

BeamReturn cast_beam_with(const HeightField& field, const Eigen::Vector3d& origin,
                          const Eigen::Vector3d& direction, const Eigen::Vector3d& spot_u,
                          const Eigen::Vector3d& spot_v, const BeamParams& params, const Footprint& fp) {
  const Eigen::Vector3d d = direction.normalized();
  const double tan_half = fp.tan_half;
  const double r_exit = fp.r_exit;
  const Pattern& pattern = fp.pattern;

  struct Echo {
    double range, energy, weight;
    Eigen::Vector3d origin, dir;
  };
  std::array<Echo, 9> echo_store;
  int n_echoes = 0;
  double weight_all = 0.0;
  int ref = -1;  // the reference echo: the first (highest-weight) sub-ray that hit
  Eigen::Vector3d ref_point = Eigen::Vector3d::Zero(), ref_normal = Eigen::Vector3d::UnitZ();
  for (int k = 0; k < pattern.n; ++k) {
    const SubRay& s = pattern.rays[k];
    weight_all += s.weight;
    const Eigen::Vector3d off = s.a * spot_u + s.b * spot_v;
    const Eigen::Vector3d o_k = origin + r_exit * off;
    const Eigen::Vector3d d_k = (d + tan_half * off).normalized();
    const RayHit h = cast_ray(field, o_k, d_k, params.cast_range_m);
    if (!h.hit) continue;
    // Remission of a diffuse surface seen at incidence angle i: material·cos(i)^γ.
    const double cos_i = std::clamp(-d_k.dot(h.normal), 0.0, 1.0);
    const double e = h.reflectivity * std::pow(cos_i, params.incidence_exponent);
    echo_store[n_echoes++] = {h.range_m, s.weight * e, s.weight, o_k, d_k};
    if (ref < 0) {
      ref = n_echoes - 1;
      ref_point = h.point;
      ref_normal = h.normal;
    }
  }
  BeamReturn out;
  const Echo* echoes_begin = echo_store.data();
  const Echo* echoes_end = echoes_begin + n_echoes;
  double e_sum = 0.0, er_sum = 0.0;
  for (const Echo* it = echoes_begin; it != echoes_end; ++it) {
    const Echo& e = *it;
    e_sum += e.energy;
    er_sum += e.energy * e.range;
  }
  const double e_mean = weight_all > 0.0 ? e_sum / weight_all : 0.0;
  if (n_echoes == 0 || !(e_sum > 0.0) || e_mean < params.min_remission) return out;
  out.echo = true;
  out.range_m = er_sum / e_sum;
  out.remission = e_mean;

  // Which sub-rays saw another surface than the reference one: off the reference's
  // tangent plane AND at a clearly different range (a smooth surface seen at grazing
  // incidence spreads the ranges but stays on its plane; the two sides of a corner are
  // off each other's planes but at nearly the same range).
  const Echo& r0 = echo_store[ref];
  double e_main = 0.0, er_main = 0.0, e_other = 0.0, er_other = 0.0;
  for (const Echo* it = echoes_begin; it != echoes_end; ++it) {
    const Echo& e = *it;
    bool other = false;
    if (std::abs(e.range - r0.range) > params.mixed_gap_min_m) {
      const double denom = e.dir.dot(ref_normal);
      if (std::abs(denom) < 1e-9) {
        other = true;
      } else {
        const double t_plane = (ref_point - e.origin).dot(ref_normal) / denom;
        other = std::abs(e.range - t_plane) > params.mixed_gap_min_m;
      }
    }
    if (other) {
      e_other += e.energy;
      er_other += e.energy * e.range;
    } else {
      e_main += e.energy;
      er_main += e.energy * e.range;
    }
  }
  if (e_other > 0.0 && e_main > 0.0) {
    const double gap = std::abs(er_other / e_other - er_main / e_main);
    if (gap > params.mixed_gap_min_m) {
      out.mixed = true;
      out.gap_m = gap;
      // Paper §4.1, Fig. 3 (area c): a spot split over a large range step reads a much
      // higher reflectivity than either surface. Modelled as a boost towards full scale
      // that grows with the gap (saturating) and with the energy share of the weaker
      // echo (full from mixed_full_share on): two overlapping echoes stretch the received
      // pulse, which reads as much more energy, even when the second echo is small.
      const double f = e_main / (e_main + e_other);
      const double balance = std::min(1.0, std::min(f, 1.0 - f) / params.mixed_full_share);
      const double s = std::clamp(
          (gap - params.mixed_gap_min_m) / (params.mixed_gap_saturation_m - params.mixed_gap_min_m), 0.0,
          1.0);
      out.remission = e_mean + (1.0 - e_mean) * params.mixed_boost * s * balance;
    }
  }
  out.remission = std::clamp(out.remission, 0.0, 1.0);
  return out;
}

}  // namespace

BeamReturn cast_beam(const HeightField& field, const Eigen::Vector3d& origin,
                     const Eigen::Vector3d& direction, const Eigen::Vector3d& spot_u,
                     const Eigen::Vector3d& spot_v, const BeamParams& params) {
  return cast_beam_with(field, origin, direction, spot_u, spot_v, params, footprint(params));
}

ScanBearings::ScanBearings(std::vector<double> bearings_rad) : rad(std::move(bearings_rad)) {
  cos.resize(rad.size());
  sin.resize(rad.size());
  for (size_t i = 0; i < rad.size(); ++i) {
    cos[i] = std::cos(rad[i]);
    sin[i] = std::sin(rad[i]);
  }
}

ScanReturns cast_scan(const HeightField& field, const Pose& first, const Pose& last, const MountParams& mount,
                      const std::vector<double>& bearings_rad, const BeamParams& params) {
  return cast_scan(field, first, last, mount, ScanBearings(bearings_rad), params);
}

ScanReturns cast_scan(const HeightField& field, const Pose& first, const Pose& last, const MountParams& mount,
                      const ScanBearings& bearings, const BeamParams& params) {
  validate(params);
  const size_t n = bearings.rad.size();
  ScanReturns out;
  out.range_m.assign(n, 0.0);
  out.remission.assign(n, 0.0);
  out.gap_m.assign(n, 0.0);
  out.echo.assign(n, 0);
  out.mixed.assign(n, 0);
  const Eigen::Isometry3d t_br = transform_br(mount);
  const Footprint fp = footprint(params);
  const double dyaw = angle_diff(last.yaw, first.yaw);
  for (size_t i = 0; i < n; ++i) {
    const double u = n > 1 ? static_cast<double>(i) / static_cast<double>(n - 1) : 0.0;
    Pose p;
    p.x = first.x + u * (last.x - first.x);
    p.y = first.y + u * (last.y - first.y);
    p.z = first.z + u * (last.z - first.z);
    p.roll = first.roll + u * (last.roll - first.roll);
    p.pitch = first.pitch + u * (last.pitch - first.pitch);
    p.yaw = first.yaw + u * dyaw;
    // [q_ij] of Eq. 11 for this beam's instant.
    const Eigen::Isometry3d q = transform_nb(p) * t_br;
    const double cb = bearings.cos[i], sb = bearings.sin[i];
    const Eigen::Vector3d dir = q.linear() * Eigen::Vector3d(cb, sb, 0.0);
    const Eigen::Vector3d su = q.linear() * Eigen::Vector3d(-sb, cb, 0.0);
    const Eigen::Vector3d sv = q.linear().col(2);
    const BeamReturn b = cast_beam_with(field, q.translation(), dir, su, sv, params, fp);
    out.range_m[i] = b.range_m;
    out.remission[i] = b.remission;
    out.gap_m[i] = b.gap_m;
    out.echo[i] = b.echo ? 1 : 0;
    out.mixed[i] = b.mixed ? 1 : 0;
  }
  return out;
}

}  // namespace ptinav::sim
