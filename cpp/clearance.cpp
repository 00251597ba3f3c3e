// Stage 6b — the corridor check (docs/clearance.md).
#include "ptinav/clearance.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <stdexcept>
#include <string>
#include <utility>

namespace ptinav {

namespace {
void require(bool ok, const char* field, const char* what) {
  if (!ok) throw std::invalid_argument(std::string("ClearanceParams.") + field + ": " + what);
}
bool finite_in(double x, double lo, double hi) { return std::isfinite(x) && x >= lo && x <= hi; }

enum Reason : std::uint8_t { kClear = 0, kUnknown = 1, kSlope = 2, kStep = 3 };
}  // namespace

void validate(const ClearanceParams& p) {
  require(finite_in(p.lookahead_m, 0.05, 10.0), "lookahead_m", "must lie in [0.05, 10] m");
  require(finite_in(p.min_free_m, 0.0, p.lookahead_m), "min_free_m", "must lie in [0, lookahead_m]");
  require(finite_in(p.safety_margin_m, 0.0, 2.0), "safety_margin_m", "must lie in [0, 2] m");
  require(finite_in(p.body_half_width_m, 0.0, 2.0), "body_half_width_m", "must lie in [0, 2] m");
  require(finite_in(p.body_front_m, 0.0, 2.0), "body_front_m", "must lie in [0, 2] m");
  require(finite_in(p.pivot_radius_m, 0.0, 2.0), "pivot_radius_m", "must lie in [0, 2] m");
  require(finite_in(p.seen_half_width_m, 0.0, 2.0), "seen_half_width_m", "must lie in [0, 2] m");
  require(finite_in(p.max_slope_deg, 0.0, 89.0), "max_slope_deg", "must lie in [0, 89] deg");
  require(finite_in(p.max_roughness_mm2, 0.0, 1e6), "max_roughness_mm2", "must lie in [0, 1e6] mm²");
  require(p.roughness_patch_half_size >= 1 && p.roughness_patch_half_size <= 8, "roughness_patch_half_size",
          "must lie in [1, 8] cells");
  require(finite_in(p.start_clear_length_m, 0.0, 20.0), "start_clear_length_m", "must lie in [0, 20] m");
  require(finite_in(p.start_clear_half_width_m, 0.0, 5.0), "start_clear_half_width_m",
          "must lie in [0, 5] m");
}

bool ClearZone::contains(double x, double y) const {
  if (!active) return false;
  const double dx = x - x_m, dy = y - y_m;
  const double c = std::cos(yaw_rad), s = std::sin(yaw_rad);
  const double u = c * dx + s * dy, v = -s * dx + c * dy;
  return u >= -behind_m && u <= length_m && std::abs(v) <= half_width_m;
}

Clearance::Clearance(const ClearanceParams& params, int sectors, int window_size, int patch_half_size,
                     double cell_size_m)
    : params_(params),
      sectors_(sectors),
      ws_(window_size),
      half_patch_(patch_half_size),
      cell_(cell_size_m),
      small_((validate(params), params.roughness_patch_half_size)) {
  if (sectors < 1 || window_size < 3 || patch_half_size < 1 || !(cell_size_m > 0.0)) {
    throw std::invalid_argument("Clearance: bad window geometry");
  }
  if (params_.enabled && params_.roughness_patch_half_size > patch_half_size) {
    throw std::invalid_argument(
        "NavigationParams.clearance.roughness_patch_half_size: must not exceed "
        "traversability.patch_half_size");
  }
  const int half = ws_ / 2;
  // The corridor must stay inside the window.
  const double reach = half * cell_;
  if (params_.enabled &&
      params_.lookahead_m +
              std::max({params_.body_half_width_m, params_.body_front_m, params_.seen_half_width_m}) +
              params_.safety_margin_m >
          reach) {
    throw std::invalid_argument(
        "NavigationParams.clearance.lookahead_m: the corridor (plus the body) leaves the window, " +
        std::to_string(reach) + " m from the RGC");
  }
  cells_.assign(sectors_, {});
  reach_.assign(sectors_, {});
  const double front = params_.body_front_m + params_.safety_margin_m;
  const double core_w = params_.safety_margin_m;
  // Roughness: patch centres under the body and d_s beyond it.
  const double rough_w = params_.body_half_width_m + params_.safety_margin_m;
  const double band_w = std::max(core_w, rough_w);
  const double ds = 0.25 * cell_;
  for (int k = 0; k < sectors_; ++k) {
    const double rho = corridor_heading_rad(k);
    const double c = std::cos(rho), s = std::sin(rho);
    // Sample the band finely and keep, per cell, its nearest distance along the path and
    // whether any sample of it lies in the core band.
    std::map<std::pair<int, int>, Cell> found;
    for (double a = 0.0; a <= params_.lookahead_m + 1e-9; a += ds) {
      for (double b = -band_w; b <= band_w + 1e-9; b += ds) {
        const double x = a * c - b * s, y = a * s + b * c;
        const int dc = static_cast<int>(std::lround(x / cell_)),
                  dr = static_cast<int>(std::lround(y / cell_));
        if (dc == 0 && dr == 0) continue;  // the RGC: the robot stands there already
        const bool core = std::abs(b) <= core_w + 1e-9;
        const bool body = std::abs(b) <= rough_w + 1e-9;
        auto key = std::make_pair(dr + half, dc + half);
        auto it = found.find(key);
        if (it == found.end()) {
          found.emplace(key, Cell{dr + half, dc + half, a, core, body});
        } else {
          it->second.s = std::min(it->second.s, a);
          it->second.core = it->second.core || core;
          it->second.body = it->second.body || body;
        }
      }
    }
    std::vector<Cell>& list = cells_[k];
    for (const auto& kv : found) list.push_back(kv.second);
    std::sort(list.begin(), list.end(), [](const Cell& p, const Cell& q) { return p.s < q.s; });
    // Cells the body's front sweeps: reached when the RGC is `front` short of them.
    std::map<std::pair<int, int>, double> swept;
    const double seen_w = params_.seen_half_width_m;
    for (double a = 0.0; a <= params_.lookahead_m + front + 1e-9; a += ds) {
      for (double b = -seen_w; b <= seen_w + 1e-9; b += ds) {
        const double x = a * c - b * s, y = a * s + b * c;
        const int dc = static_cast<int>(std::lround(x / cell_)),
                  dr = static_cast<int>(std::lround(y / cell_));
        const double at = std::max(0.0, a - front);
        auto key = std::make_pair(dr + half, dc + half);
        auto it = swept.find(key);
        if (it == swept.end()) swept.emplace(key, at);
        else it->second = std::min(it->second, at);
      }
    }
    std::vector<Reach>& rl = reach_[k];
    for (const auto& kv : swept) rl.push_back(Reach{kv.first.first, kv.first.second, kv.second});
    std::sort(rl.begin(), rl.end(), [](const Reach& p, const Reach& q) { return p.s < q.s; });
  }
  // The turn-in-place circle.
  const double seen_r = params_.pivot_radius_m + params_.safety_margin_m;
  const double rough_r = std::max(0.0, seen_r - params_.roughness_patch_half_size * cell_);
  const int reach_cells = static_cast<int>(std::ceil(seen_r / cell_));
  for (int dr = -reach_cells; dr <= reach_cells; ++dr) {
    for (int dc = -reach_cells; dc <= reach_cells; ++dc) {
      const double d = std::hypot(dr, dc) * cell_;
      if (d <= seen_r) pivot_seen_.push_back(Reach{dr + half, dc + half, d});
      if (d <= rough_r) pivot_rough_.push_back(Reach{dr + half, dc + half, d});
    }
  }
}

double Clearance::corridor_heading_rad(int k) const { return (k + 0.5) * (kTwoPi / sectors_); }

void Clearance::compute(const Eigen::Ref<const GridD>& elevation, const Eigen::Ref<const GridU8>& seen,
                        const PatchFitter& fitter, int min_count, bool conventional, double rgc_x_m,
                        double rgc_y_m, double goal_distance_m, const ClearZone& zone, ClearanceResult& out) {
  const ClearanceParams& p = params_;
  out.free_m.assign(sectors_, p.lookahead_m);
  out.blocked.assign(sectors_, 0);
  out.reason.assign(sectors_, kClear);
  out.blocked_sectors = 0;
  out.pivot_free = true;
  out.pivot_reason = kClear;
  if (!p.enabled) return;
  const int g = static_cast<int>(elevation.rows());
  if (g != ws_ + 2 * half_patch_ || elevation.cols() != g || seen.rows() != g || seen.cols() != g ||
      fitter.rows() != ws_ || fitter.cols() != ws_) {
    throw std::invalid_argument("Clearance::compute: grid or fits do not match the window");
  }
  const int half = ws_ / 2;
  const double goal_d = std::isfinite(goal_distance_m) ? std::max(goal_distance_m, 0.0) : p.lookahead_m;
  const double length = std::min(p.lookahead_m, goal_d);  // nothing beyond the goal counts
  const double need = std::min(p.min_free_m, length);
  const std::vector<double>& nx = fitter.normal_x();
  const std::vector<double>& ny = fitter.normal_y();
  const std::vector<double>& nz = fitter.normal_z();
  const std::vector<int>& cnt = fitter.count();
  // The roughness test's small patches over the same window.
  TraversabilityParams small_ti;
  small_ti.patch_half_size = p.roughness_patch_half_size;
  const int small_min = min_seen_cells(small_ti);
  small_.fit(elevation, seen, cell_, half_patch_, half_patch_, ws_, ws_, small_min);
  const std::vector<double>& res = small_.residual_m2();
  const std::vector<int>& small_cnt = small_.count();
  for (int k = 0; k < sectors_; ++k) {
    const double rho = corridor_heading_rad(k);
    const double cr = std::cos(rho), sr = std::sin(rho);
    double free = length;
    std::uint8_t why = kClear;
    for (const Cell& cell : cells_[k]) {
      if (cell.s >= free) break;  // sorted by s: nothing nearer remains
      const int i = cell.r * ws_ + cell.c;
      const bool known = cnt[i] >= min_count && std::isfinite(nz[i]);
      if (cell.core) {
        if (!known) {
          const double x = rgc_x_m + (cell.c - half) * cell_, y = rgc_y_m + (cell.r - half) * cell_;
          if (!zone.contains(x, y)) {
            free = cell.s;
            why = kUnknown;
            break;
          }
          continue;
        }
        const Eigen::Vector3d n(nx[i], ny[i], nz[i]);
        if (slope_deg(n, cr, sr, conventional) > p.max_slope_deg) {
          free = cell.s;
          why = kSlope;
          break;
        }
      }
      if (!cell.body || !known || small_cnt[i] < small_min || !std::isfinite(res[i])) continue;
      // The residual the small patch's plane leaves (σ/N of Eq. 16, in mm²): a step, not
      // a slope, and hardly a crest.
      const double step = res[i] * 1e6 / small_cnt[i];
      if (step > p.max_roughness_mm2) {
        free = cell.s;
        why = kStep;
        break;
      }
    }
    // Ground the body would reach before it was seen (outside the start's blind zone).
    const int off = half_patch_;
    for (const Reach& cell : reach_[k]) {
      if (!p.require_seen_under_body || cell.s >= free) break;
      if (seen(cell.r + off, cell.c + off)) continue;
      const double x = rgc_x_m + (cell.c - half) * cell_, y = rgc_y_m + (cell.r - half) * cell_;
      if (zone.contains(x, y)) continue;
      free = cell.s;
      why = kUnknown;
      break;
    }
    // The robot stops a cell short of what ends its corridor.
    out.free_m[k] = why == kClear ? free : std::max(0.0, free - 0.5 * cell_);
    out.reason[k] = why;
    if (why != kClear && out.free_m[k] < need) {
      out.blocked[k] = 1;
      ++out.blocked_sectors;
    }
  }
  // A turn in place: the circle the body sweeps must be seen and smooth.
  if (!p.check_pivot) return;
  for (const Reach& cell : pivot_rough_) {
    const int i = cell.r * ws_ + cell.c;
    if (small_cnt[i] >= small_min && std::isfinite(res[i]) &&
        res[i] * 1e6 / small_cnt[i] > p.max_roughness_mm2) {
      out.pivot_free = false;
      out.pivot_reason = kStep;
      return;
    }
  }
  if (!p.require_seen_under_body) return;
  const int off = half_patch_;
  for (const Reach& cell : pivot_seen_) {
    if (seen(cell.r + off, cell.c + off)) continue;
    const double x = rgc_x_m + (cell.c - half) * cell_, y = rgc_y_m + (cell.r - half) * cell_;
    if (zone.contains(x, y)) continue;
    out.pivot_free = false;
    out.pivot_reason = kUnknown;
    return;
  }
}

}  // namespace ptinav
