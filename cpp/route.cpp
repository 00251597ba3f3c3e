// Stage 8 — the route (docs/route.md).
#include "ptinav/route.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <functional>
#include <limits>
#include <queue>
#include <stdexcept>
#include <string>
#include <utility>

namespace ptinav {

namespace {
void require(bool ok, const char* field, const char* what) {
  if (!ok) throw std::invalid_argument(std::string("RouteParams.") + field + ": " + what);
}
bool finite_in(double x, double lo, double hi) { return std::isfinite(x) && x >= lo && x <= hi; }

constexpr float kInf = std::numeric_limits<float>::infinity();
enum Kind : std::uint8_t { kUnseen = 0, kSeen = 1, kObstacle = 2, kClosed = 3 };

// The 16 moves of the 5 × 5 stencil, counter-clockwise from +x, and for each the cells
// it passes (the knight's moves pass two; the others none).
struct Move {
  int di, dj;
};
constexpr Move kMoves[16] = {{1, 0},  {2, 1},   {1, 1},   {1, 2},   {0, 1},  {-1, 2}, {-1, 1}, {-2, 1},
                             {-1, 0}, {-2, -1}, {-1, -1}, {-1, -2}, {0, -1}, {1, -2}, {1, -1}, {2, -1}};
constexpr double kMaxPlanCells = 4.0e6;
constexpr double kCos45 = 0.70710678118654752;
// The low-step test's blocks reach this many map cells either side of an edge.
constexpr int kEdgeReach = 4;
// … and this many along it, either side of the cell (5 rows).
constexpr int kEdgeHalfLength = 2;
// What the low-step test allows per unit change of gradient across the blocks [m]: a
// change of slope answers with up to 0.06 of it (docs/route.md).
constexpr double kBendAllowance = 0.08;  // bound on the grid whatever the parameters say

// Cells a knight's move (di, dj) passes: the step along the long axis, and the diagonal.
void passed(const Move& m, Move out[2]) {
  const int si = (m.di > 0) - (m.di < 0), sj = (m.dj > 0) - (m.dj < 0);
  if (std::abs(m.di) == 2) {
    out[0] = {si, 0};
    out[1] = {si, sj};
  } else {
    out[0] = {0, sj};
    out[1] = {si, sj};
  }
}
}  // namespace

void validate(const RouteParams& p) {
  require(p.cell_factor >= 1 && p.cell_factor <= 8, "cell_factor", "must lie in [1, 8] map cells");
  require(finite_in(p.replan_period_s, 0.0, 60.0), "replan_period_s", "must lie in [0, 60] s");
  require(finite_in(p.unknown_cost, 1.0, 1000.0), "unknown_cost", "must lie in [1, 1000]");
  require(finite_in(p.lookahead_m, 0.1, 10.0), "lookahead_m", "must lie in [0.1, 10] m");
  require(finite_in(p.margin_m, 0.0, 50.0), "margin_m", "must lie in [0, 50] m");
  require(finite_in(p.max_extent_m, 5.0, 500.0), "max_extent_m", "must lie in [5, 500] m");
  require(finite_in(p.probe_radius_m, 0.0, 5.0), "probe_radius_m", "must lie in [0, 5] m");
  require(finite_in(p.probe_time_s, 0.0, 600.0), "probe_time_s", "must lie in [0, 600] s");
  require(finite_in(p.give_up_s, 0.0, 600.0), "give_up_s", "must lie in [0, 600] s");
  require(finite_in(p.ramp_slope_deg, 0.5, 45.0), "ramp_slope_deg", "must lie in [0.5, 45] deg");
  require(finite_in(p.max_step_m, 0.005, 1.0), "max_step_m", "must lie in [0.005, 1] m");
  require(finite_in(p.low_step_radius_m, 0.0, 50.0), "low_step_radius_m", "must lie in [0, 50] m");
  require(finite_in(p.pti_radius_m, 0.0, 50.0), "pti_radius_m", "must lie in [0, 50] m");
}

RoutePlanner::RoutePlanner(const RouteParams& params, const ClearanceParams& clearance, double map_cell_m,
                           int min_count_small)
    : p_((validate(params), params)),
      c_(clearance),
      map_cell_(map_cell_m),
      plan_cell_(map_cell_m * params.cell_factor),
      min_small_(min_count_small),
      small_(clearance.roughness_patch_half_size) {
  if (!(map_cell_m > 0.0)) throw std::invalid_argument("RoutePlanner: bad map cell size");
  const double side = p_.max_extent_m / plan_cell_;
  if (p_.enabled && side * side > kMaxPlanCells) {
    throw std::invalid_argument("NavigationParams.route.max_extent_m: the plan grid would exceed " +
                                std::to_string(static_cast<long long>(kMaxPlanCells)) +
                                " plan cells; raise cell_factor or lower max_extent_m");
  }
}

void RoutePlanner::reset(double goal_x_m, double goal_y_m) {
  probe_.clear();
  have_plan_ = have_t_ = no_route_ = false;
  state_ = RouteState{};
  set_goal(goal_x_m, goal_y_m);
}

void RoutePlanner::set_goal(double goal_x_m, double goal_y_m) {
  goal_x_ = goal_x_m;
  goal_y_ = goal_y_m;
  goal_changed_ = true;
  no_route_ = false;
  state_.exhausted = false;
}

std::int64_t RoutePlanner::key(int pi, int pj) const {
  return (static_cast<std::int64_t>(pi) << 32) ^ static_cast<std::uint32_t>(pj);
}

bool RoutePlanner::plan_cell_unseen(const TerrainMap& map, int pi, int pj) const {
  const int f = p_.cell_factor;
  int seen = 0;
  for (int dj = 0; dj < f; ++dj)
    for (int di = 0; di < f; ++di) seen += map.seen(pi * f + di, pj * f + dj) ? 1 : 0;
  return 2 * seen < f * f;  // fewer than half of its map cells seen
}

const RouteState& RoutePlanner::update(const TerrainMap& map, const Pose& pose, double t_s,
                                       const ClearZone& zone) {
  const double dt = have_t_ ? std::max(0.0, t_s - last_t_) : 0.0;
  last_t_ = t_s;
  have_t_ = true;
  // Probe: unseen plan cells near the robot's centre accumulate time.
  if (p_.probe_radius_m > 0.0 && dt > 0.0) {
    const int r = static_cast<int>(std::ceil(p_.probe_radius_m / plan_cell_));
    const int ci = static_cast<int>(std::floor(pose.x / plan_cell_));
    const int cj = static_cast<int>(std::floor(pose.y / plan_cell_));
    for (int pj = cj - r; pj <= cj + r; ++pj) {
      for (int pi = ci - r; pi <= ci + r; ++pi) {
        const double x = (pi + 0.5) * plan_cell_, y = (pj + 0.5) * plan_cell_;
        if (std::hypot(x - pose.x, y - pose.y) > p_.probe_radius_m) continue;
        if (zone.contains(x, y) || !plan_cell_unseen(map, pi, pj)) continue;
        float& acc = probe_[key(pi, pj)];
        const bool was = acc >= p_.probe_time_s;
        acc += static_cast<float>(dt);
        if (!was && acc >= p_.probe_time_s) ++state_.probed_cells;
      }
    }
  }
  if (!have_plan_ || goal_changed_ || t_s - last_plan_t_ >= p_.replan_period_s) {
    replan(map, pose);
    last_plan_t_ = t_s;
    have_plan_ = true;
    goal_changed_ = false;
  }
  follow(pose);
  if (state_.has_route) {
    no_route_ = false;
  } else if (!no_route_) {
    no_route_ = true;
    no_route_since_ = t_s;
  }
  state_.exhausted = no_route_ && t_s - no_route_since_ >= p_.give_up_s;
  return state_;
}

void RoutePlanner::replan(const TerrainMap& map, const Pose& pose) {
  using Clock = std::chrono::steady_clock;
  const Clock::time_point t0 = Clock::now();
  const int f = p_.cell_factor;
  // The grid: the map's seen tiles, the robot and the goal, plus the margin, bounded.
  double x0 = std::min(pose.x, goal_x_), x1 = std::max(pose.x, goal_x_);
  double y0 = std::min(pose.y, goal_y_), y1 = std::max(pose.y, goal_y_);
  CellIndex lo, hi;
  if (map.seen_bounds(&lo, &hi)) {
    x0 = std::min(x0, lo.i * map_cell_);
    y0 = std::min(y0, lo.j * map_cell_);
    x1 = std::max(x1, (hi.i + 1) * map_cell_);
    y1 = std::max(y1, (hi.j + 1) * map_cell_);
  }
  const double half_ext = 0.5 * p_.max_extent_m;
  x0 = std::max(x0 - p_.margin_m, pose.x - half_ext);
  y0 = std::max(y0 - p_.margin_m, pose.y - half_ext);
  x1 = std::min(x1 + p_.margin_m, pose.x + half_ext);
  y1 = std::min(y1 + p_.margin_m, pose.y + half_ext);
  pi0_ = static_cast<int>(std::floor(x0 / plan_cell_));
  pj0_ = static_cast<int>(std::floor(y0 / plan_cell_));
  ni_ = std::max(1, static_cast<int>(std::ceil(x1 / plan_cell_)) - pi0_);
  nj_ = std::max(1, static_cast<int>(std::ceil(y1 / plan_cell_)) - pj0_);
  const std::size_t n = static_cast<std::size_t>(ni_) * nj_;

  // The map under the grid, with the small patches' reach around it.
  const int hp = c_.roughness_patch_half_size;
  const int bd = std::max(hp, kEdgeReach);  // the window's border around the grid [map cells]
  const int mi0 = pi0_ * f - bd, mj0 = pj0_ * f - bd;
  const int mw = ni_ * f + 2 * bd, mh = nj_ * f + 2 * bd;
  const int side = std::max(mw, mh) | 1;  // the window is square and odd
  elevation_.resize(side, side);
  seen_.resize(side, side);
  const int half = side / 2;
  map.extract_window(mi0 + half, mj0 + half, side, elevation_, seen_);
  seen_u8_ = seen_.cast<std::uint8_t>();
  small_.fit(elevation_, seen_u8_, map_cell_, bd, bd, mh - 2 * bd, mw - 2 * bd, min_small_);
  const std::vector<double>& res = small_.residual_m2();
  const std::vector<int>& cnt = small_.count();
  const std::vector<double>& nx = small_.normal_x();
  const std::vector<double>& ny = small_.normal_y();
  const std::vector<double>& nz = small_.normal_z();

  // Steps: map cells whose small patch leaves more than the roughness limit (σ/N).
  const int rows_m = nj_ * f, cols_m = ni_ * f;
  std::vector<std::uint8_t> rough(static_cast<std::size_t>(rows_m) * cols_m, 0);
  for (int k = 0; k < rows_m * cols_m; ++k) {
    if (cnt[k] >= min_small_ && std::isfinite(res[k]) && res[k] * 1e6 / cnt[k] > c_.max_roughness_mm2)
      rough[k] = 1;
  }
  // Low steps (2–5 cm), which the roughness test does not see: across every edge between
  // map cells, the mean height of the two cells on each side (five cells along the edge)
  // less what the slope beyond them predicts. On a plane, and on a change of slope at the
  // edge, that leaves nothing; a step leaves its height. Blocks of ten cells average
  // out the cell-to-cell noise of the map. Summed-area tables make each block O(1).
  std::vector<std::uint8_t> edge(rough.size(), 0);
  {
    const int W = side;
    std::vector<double> sum_h(static_cast<std::size_t>(W + 1) * (W + 1), 0.0), sum_n(sum_h.size(), 0.0);
    for (int r = 0; r < W; ++r) {
      double rh = 0.0, rn = 0.0;
      for (int c = 0; c < W; ++c) {
        if (seen_(r, c)) {
          rh += elevation_(r, c);
          rn += 1.0;
        }
        const std::size_t k = static_cast<std::size_t>(r + 1) * (W + 1) + (c + 1);
        sum_h[k] = sum_h[k - (W + 1)] + rh;
        sum_n[k] = sum_n[k - (W + 1)] + rn;
      }
    }
    // Mean height of window rows [r0, r1) × columns [c0, c1); NaN when fewer than 60 % seen.
    auto block = [&](int r0, int r1, int c0, int c1) {
      auto at = [&](const std::vector<double>& t, int r, int c) {
        return t[static_cast<std::size_t>(r) * (W + 1) + c];
      };
      const double nn = at(sum_n, r1, c1) - at(sum_n, r0, c1) - at(sum_n, r1, c0) + at(sum_n, r0, c0);
      if (nn < 0.6 * (r1 - r0) * (c1 - c0)) return std::numeric_limits<double>::quiet_NaN();
      return (at(sum_h, r1, c1) - at(sum_h, r0, c1) - at(sum_h, r1, c0) + at(sum_h, r0, c0)) / nn;
    };
    const int L = kEdgeHalfLength;
    // The response at the edge on the −x side of map cell (r, c) (dir 0) and on its −y
    // side (dir 1).
    std::vector<float> resp[2];
    for (int dir = 0; dir < 2; ++dir) resp[dir].assign(rough.size(), std::numeric_limits<float>::quiet_NaN());
    for (int r = 0; r < rows_m; ++r) {
      for (int c = 0; c < cols_m; ++c) {
        const int wr = r + bd, wc = c + bd;  // window coordinates of map cell (r, c)
        const double x = (pi0_ * f + c + 0.5) * map_cell_, y = (pj0_ * f + r + 0.5) * map_cell_;
        if (std::hypot(x - pose.x, y - pose.y) > p_.low_step_radius_m) continue;
        for (int dir = 0; dir < 2; ++dir) {
          double ll, l0, r0, rr;
          if (dir == 0) {
            ll = block(wr - L, wr + L + 1, wc - 4, wc - 2);
            l0 = block(wr - L, wr + L + 1, wc - 2, wc);
            r0 = block(wr - L, wr + L + 1, wc, wc + 2);
            rr = block(wr - L, wr + L + 1, wc + 2, wc + 4);
          } else {
            ll = block(wr - 4, wr - 2, wc - L, wc + L + 1);
            l0 = block(wr - 2, wr, wc - L, wc + L + 1);
            r0 = block(wr, wr + 2, wc - L, wc + L + 1);
            rr = block(wr + 2, wr + 4, wc - L, wc + L + 1);
          }
          // A change of slope near the edge (a steep ramp's foot or crest) answers too, by
          // up to 6 cm per unit change of gradient at the edges next to it: that much is
          // allowed, the gradients taken from the outer blocks.
          const double bend = std::abs((rr - r0) - (l0 - ll)) / (2.0 * map_cell_);
          const double step = std::abs((r0 - l0) - 0.5 * ((rr - r0) + (l0 - ll))) - kBendAllowance * bend;
          resp[dir][static_cast<std::size_t>(r) * cols_m + c] = static_cast<float>(step);
        }
      }
    }
    // A step answers at its own edge with its height, and within three edges of it with
    // at most half of that: an edge counts only where its answer is the largest within
    // three edges across it.
    for (int r = 0; r < rows_m; ++r) {
      for (int c = 0; c < cols_m; ++c) {
        for (int dir = 0; dir < 2; ++dir) {
          const float a = resp[dir][static_cast<std::size_t>(r) * cols_m + c];
          if (!(a > p_.max_step_m)) continue;  // NaN: not enough seen
          bool peak = true;
          for (int d = -3; d <= 3 && peak; ++d) {
            if (d == 0) continue;
            const int rr = dir == 0 ? r : r + d, cc = dir == 0 ? c + d : c;
            if (rr < 0 || cc < 0 || rr >= rows_m || cc >= cols_m) continue;
            const float b = resp[dir][static_cast<std::size_t>(rr) * cols_m + cc];
            if (b > a || (b == a && d < 0)) peak = false;
          }
          if (!peak) continue;
          edge[static_cast<std::size_t>(r) * cols_m + c] = 1;
          const int pr = dir == 0 ? r : r - 1, pc = dir == 0 ? c - 1 : c;
          if (pr >= 0 && pc >= 0) edge[static_cast<std::size_t>(pr) * cols_m + pc] = 1;
        }
      }
    }
  }
  // A plan cell's centre stands for the robot's centre there. It is closed when a step's
  // patch centre lies within r + d_s − l·cell of it (the corridor check's band: the patches
  // reach l cells, so the body stays d_s from the step), plus half a map cell.
  const double step_reach =
      std::max(0.0, c_.body_half_width_m + c_.safety_margin_m - hp * map_cell_) + 0.5 * map_cell_;
  const int sr = static_cast<int>(std::ceil(step_reach / map_cell_));
  std::vector<Move> step_disc;
  for (int dj = -sr; dj <= sr; ++dj)
    for (int di = -sr; di <= sr; ++di)
      if (std::hypot(di, dj) * map_cell_ <= step_reach) step_disc.push_back({di, dj});
  // A low step is marked on the two cells at the edge itself: the body keeps r + d_s.
  const double edge_reach = c_.body_half_width_m + c_.safety_margin_m + 0.5 * map_cell_;
  const int er = static_cast<int>(std::ceil(edge_reach / map_cell_));
  std::vector<Move> edge_disc;
  for (int dj = -er; dj <= er; ++dj)
    for (int di = -er; di <= er; ++di)
      if (std::hypot(di, dj) * map_cell_ <= edge_reach) edge_disc.push_back({di, dj});

  // Judge every plan cell.
  kind_.assign(n, kUnseen);
  dirs_.assign(n, 0);
  std::vector<std::uint8_t> close_around(n, 0);  // obstacles the body keeps r + d_s from
  int obstacles = 0;
  // Half the widest gap between neighbouring moves of the stencil (26.6° between 0° and
  // the knight's move (2, 1)).
  const double half_gap = 0.5 * std::atan2(1.0, 2.0);
  const int centre = f / 2;  // the map cell at (or next to) the plan cell's centre
  const double cos_max = std::cos(deg2rad(c_.max_slope_deg));
  const double cos_ramp = std::cos(deg2rad(p_.ramp_slope_deg));
  // Clearly level: under half the ramp slope. The cells between (a ramp's foot or top,
  // where a patch holds both) are neither, so that a foot's ragged edge is no side.
  const double cos_level = std::cos(deg2rad(0.5 * p_.ramp_slope_deg));
  level_.assign(n, 0);
  fall_.assign(2 * n, 0.0f);
  for (int r = 0; r < nj_; ++r) {
    for (int c = 0; c < ni_; ++c) {
      const std::size_t idx = static_cast<std::size_t>(r) * ni_ + c;
      int seen = 0;
      Eigen::Vector3d normal(0.0, 0.0, 0.0);
      for (int dr = 0; dr < f; ++dr) {
        for (int dc = 0; dc < f; ++dc) {
          const int k = (r * f + dr) * cols_m + (c * f + dc);
          if (!seen_(r * f + dr + bd, c * f + dc + bd)) continue;
          ++seen;
          if (cnt[k] >= min_small_ && std::isfinite(nz[k])) normal += Eigen::Vector3d(nx[k], ny[k], nz[k]);
        }
      }
      bool step = false;
      const int mr = r * f + centre, mc = c * f + centre;
      for (const Move& m : step_disc) {
        const int rr = mr + m.dj, cc = mc + m.di;
        if (rr < 0 || cc < 0 || rr >= rows_m || cc >= cols_m) continue;
        if (rough[static_cast<std::size_t>(rr) * cols_m + cc]) {
          step = true;
          break;
        }
      }
      for (std::size_t q = 0; !step && q < edge_disc.size(); ++q) {
        const int rr = mr + edge_disc[q].dj, cc = mc + edge_disc[q].di;
        if (rr < 0 || cc < 0 || rr >= rows_m || cc >= cols_m) continue;
        if (edge[static_cast<std::size_t>(rr) * cols_m + cc]) step = true;
      }
      const bool unseen = 2 * seen < f * f || normal.norm() < 1e-9;
      const auto pr = probe_.find(key(pi0_ + c, pj0_ + r));
      if (unseen && pr != probe_.end() && pr->second >= p_.probe_time_s) {
        kind_[idx] = kObstacle;
        close_around[idx] = 1;
        ++obstacles;
        continue;
      }
      if (step) {
        kind_[idx] = kObstacle;
        ++obstacles;
        continue;
      }
      if (unseen) continue;
      kind_[idx] = kSeen;
      normal.normalize();
      // The fall line of a sloped cell (its plane's horizontal normal direction).
      const double horiz = std::hypot(normal.x(), normal.y());
      if (normal.z() >= cos_level) level_[idx] = 1;
      if (normal.z() < cos_ramp && horiz > 0.0) {
        fall_[2 * idx] = static_cast<float>(normal.x() / horiz);
        fall_[2 * idx + 1] = static_cast<float>(normal.y() / horiz);
      }
      // Directions in which some heading within half a gap holds roll and pitch; on a
      // plane no steeper than the limit, every heading does.
      if (normal.z() >= cos_max) {
        dirs_[idx] = 0xffff;
        continue;
      }
      std::uint16_t bits = 0;
      for (int d = 0; d < 16; ++d) {
        const double base = std::atan2(kMoves[d].dj, kMoves[d].di);
        for (int s = -2; s <= 2; ++s) {
          const double psi = base + 0.5 * s * half_gap;
          if (slope_deg(normal, std::cos(psi), std::sin(psi), false) <= c_.max_slope_deg) {
            bits = static_cast<std::uint16_t>(bits | (1u << d));
            break;
          }
        }
      }
      dirs_[idx] = bits;
    }
  }
  std::vector<std::uint8_t> low_step(n, 0);
  // A ramp's side: where a ramp cell meets level ground along a boundary whose normal
  // lies more than 45° off the ramp's fall line. The boundary's normal is the mean
  // direction to the cell's clearly level neighbours (the grid's edges would make a staircase of
  // any boundary that is not axis-aligned). A side face, the wall of a ramp cut or a
  // flare's curb line grows there from nothing: its low part is no step the maps show.
  for (int r = 0; r < nj_; ++r) {
    for (int c = 0; c < ni_; ++c) {
      const std::size_t w = static_cast<std::size_t>(r) * ni_ + c;
      if (kind_[w] != kSeen || !sloped(w)) continue;
      const double wx = (pi0_ + c + 0.5) * plan_cell_, wy = (pj0_ + r + 0.5) * plan_cell_;
      if (std::hypot(wx - pose.x, wy - pose.y) > p_.low_step_radius_m) continue;
      double ox = 0.0, oy = 0.0;
      for (int dr = -1; dr <= 1; ++dr) {
        for (int dc = -1; dc <= 1; ++dc) {
          const int cc = c + dc, rr = r + dr;
          if ((dc == 0 && dr == 0) || cc < 0 || rr < 0 || cc >= ni_ || rr >= nj_) continue;
          const std::size_t b = static_cast<std::size_t>(rr) * ni_ + cc;
          if (kind_[b] != kSeen || !level_[b]) continue;
          const double len = std::hypot(dc, dr);
          ox += dc / len;
          oy += dr / len;
        }
      }
      const double on = std::hypot(ox, oy);
      if (on < 1e-9) continue;
      if (std::abs(fall_[2 * w] * ox + fall_[2 * w + 1] * oy) / on >= kCos45) continue;  // foot or top
      // The level cells beyond the side are the obstacle; closing around them keeps the
      // robot's centre r + d_s inside the side.
      for (int dr = -1; dr <= 1; ++dr) {
        for (int dc = -1; dc <= 1; ++dc) {
          const int cc = c + dc, rr = r + dr;
          if (cc < 0 || rr < 0 || cc >= ni_ || rr >= nj_) continue;
          const std::size_t b = static_cast<std::size_t>(rr) * ni_ + cc;
          if (kind_[b] == kSeen && level_[b]) low_step[b] = 1;
        }
      }
    }
  }
  for (std::size_t i = 0; i < n; ++i) {
    if (!low_step[i]) continue;
    kind_[i] = kObstacle;
    close_around[i] = 1;
    ++obstacles;
  }
  // Ground not seen from close by, and low steps: the body keeps r + d_s from them.
  const double reach = c_.body_half_width_m + c_.safety_margin_m + 0.5 * plan_cell_;
  const int rc = static_cast<int>(std::ceil(reach / plan_cell_));
  std::vector<Move> disc;
  for (int dj = -rc; dj <= rc; ++dj)
    for (int di = -rc; di <= rc; ++di)
      if ((di != 0 || dj != 0) && std::hypot(di, dj) * plan_cell_ <= reach) disc.push_back({di, dj});
  for (int r = 0; r < nj_; ++r) {
    for (int c = 0; c < ni_; ++c) {
      if (!close_around[static_cast<std::size_t>(r) * ni_ + c]) continue;
      for (const Move& m : disc) {
        const int cc = c + m.di, rr = r + m.dj;
        if (cc < 0 || rr < 0 || cc >= ni_ || rr >= nj_) continue;
        std::uint8_t& k = kind_[static_cast<std::size_t>(rr) * ni_ + cc];
        if (k != kObstacle) k = kClosed;
      }
    }
  }

  // Dijkstra from the goal's plan cell.
  cost_.assign(n, kInf);
  next_.assign(n, -1);
  const int gc = static_cast<int>(std::floor(goal_x_ / plan_cell_)) - pi0_;
  const int gr = static_cast<int>(std::floor(goal_y_ / plan_cell_)) - pj0_;
  using Item = std::pair<float, std::int32_t>;
  std::priority_queue<Item, std::vector<Item>, std::greater<Item>> open;
  if (gc >= 0 && gr >= 0 && gc < ni_ && gr < nj_) {
    const std::int32_t g = gr * ni_ + gc;
    cost_[g] = 0.0f;
    open.push({0.0f, g});
  }
  auto passable = [&](std::size_t i) { return kind_[i] == kSeen || kind_[i] == kUnseen; };
  auto weight = [&](std::size_t i) { return kind_[i] == kUnseen ? p_.unknown_cost : 1.0; };
  while (!open.empty()) {
    const Item top = open.top();
    open.pop();
    const std::int32_t u = top.second;
    if (top.first > cost_[u]) continue;
    const int ur = u / ni_, uc = u % ni_;
    const bool goal_cell = top.first == 0.0f;
    if (!goal_cell && !passable(u)) continue;
    for (int d = 0; d < 16; ++d) {
      const Move& m = kMoves[d];
      const int vc = uc + m.di, vr = ur + m.dj;
      if (vc < 0 || vr < 0 || vc >= ni_ || vr >= nj_) continue;
      const std::int32_t v = vr * ni_ + vc;
      if (!passable(v)) continue;
      // The robot drives v → u: direction d reversed, which holds the same roll and pitch
      // magnitudes; both cells must allow it.
      if (kind_[v] == kSeen && !(dirs_[v] >> d & 1u)) continue;
      if (kind_[u] == kSeen && !(dirs_[u] >> d & 1u)) continue;
      if (!along_fall_line(u, v, m.di, m.dj)) continue;
      if (std::abs(m.di) + std::abs(m.dj) == 3) {
        Move via[2];
        passed(m, via);
        bool ok = true;
        for (const Move& w : via) {
          const std::int32_t x = (ur + w.dj) * ni_ + (uc + w.di);
          if (!passable(x)) ok = false;
        }
        if (!ok) continue;
      }
      const double len = std::hypot(m.di, m.dj) * plan_cell_;
      const float nc = top.first + static_cast<float>(len * 0.5 * (weight(u) + weight(v)));
      if (nc < cost_[v]) {
        cost_[v] = nc;
        next_[v] = u;
        open.push({nc, v});
      }
    }
  }
  state_.plan_cells = static_cast<int>(n);
  state_.obstacle_cells = obstacles;
  state_.plan_s = std::chrono::duration<double>(Clock::now() - t0).count();
}

void RoutePlanner::follow(const Pose& pose) {
  state_.has_route = false;
  state_.target = Eigen::Vector2d(goal_x_, goal_y_);
  state_.cost_m = std::numeric_limits<double>::infinity();
  if (ni_ == 0 || nj_ == 0) return;
  const int c0 = static_cast<int>(std::floor(pose.x / plan_cell_)) - pi0_;
  const int r0 = static_cast<int>(std::floor(pose.y / plan_cell_)) - pj0_;
  // The robot's own plan cell may be closed (it stands near a curb): start from the
  // cheapest cell within its body's reach.
  std::int32_t start = -1;
  double best = std::numeric_limits<double>::infinity();
  const int rc = static_cast<int>(std::ceil((c_.body_half_width_m + c_.safety_margin_m) / plan_cell_)) + 1;
  for (int dr = -rc; dr <= rc; ++dr) {
    for (int dc = -rc; dc <= rc; ++dc) {
      const int c = c0 + dc, r = r0 + dr;
      if (c < 0 || r < 0 || c >= ni_ || r >= nj_) continue;
      const std::int32_t i = r * ni_ + c;
      if (!std::isfinite(cost_[i])) continue;
      const double total = cost_[i] + 2.0 * std::hypot(dc, dr) * plan_cell_;
      if (total < best) {
        best = total;
        start = i;
      }
    }
  }
  if (start < 0) return;
  state_.has_route = true;
  state_.cost_m = best;
  // Walk the way up to lookahead_m from the robot, and aim at the farthest point of it
  // the robot's centre reaches in a straight line (visible()): a way that turns, onto a
  // ramp at its foot say, is not cut short across the cells closed beside it.
  const Eigen::Vector2d from(pose.x, pose.y);
  std::int32_t i = start;
  bool aims_at_goal = false;
  for (int steps = 0; steps < ni_ * nj_; ++steps) {
    const bool last = next_[i] < 0;  // the goal's cell: the goal itself
    const Eigen::Vector2d at =
        last ? Eigen::Vector2d(goal_x_, goal_y_)
             : Eigen::Vector2d((pi0_ + i % ni_ + 0.5) * plan_cell_, (pj0_ + i / ni_ + 0.5) * plan_cell_);
    if (i == start || visible(from, at)) {
      state_.target = at;
      aims_at_goal = last;
    }
    if (last || (at - from).norm() >= p_.lookahead_m) break;
    i = next_[i];
  }
  // The steering reads the target's direction, and its distance as the goal's (it slows
  // within slowdown_radius_m and stops within goal_tolerance_m of it): a point of the way
  // is put lookahead_m out along its direction.
  const Eigen::Vector2d aim = state_.target - from;
  if (!aims_at_goal && aim.norm() > 1e-9 && aim.norm() < p_.lookahead_m) {
    state_.target = from + aim * (p_.lookahead_m / aim.norm());
  }
}

bool RoutePlanner::sloped(std::size_t i) const { return fall_[2 * i] != 0.0f || fall_[2 * i + 1] != 0.0f; }

bool RoutePlanner::along_fall_line(std::size_t a, std::size_t b, double dx, double dy) const {
  const bool sa = sloped(a), sb = sloped(b);
  if (sa == sb) return true;
  const std::size_t w = sa ? a : b;
  return std::abs(fall_[2 * w] * dx + fall_[2 * w + 1] * dy) >= kCos45 * std::hypot(dx, dy);
}

bool RoutePlanner::visible(const Eigen::Vector2d& from, const Eigen::Vector2d& to) const {
  const Eigen::Vector2d d = to - from;
  const double len = d.norm();
  if (len < 1e-9) return true;
  const Eigen::Vector2d u = d / len;
  // The move of the stencil nearest the segment's heading: its bit in dirs_ says whether
  // a sloped cell lets the robot drive that way.
  int move = 0;
  double best = -2.0;
  for (int k = 0; k < 16; ++k) {
    const double c = (kMoves[k].di * u.x() + kMoves[k].dj * u.y()) / std::hypot(kMoves[k].di, kMoves[k].dj);
    if (c > best) {
      best = c;
      move = k;
    }
  }
  const int samples = static_cast<int>(std::ceil(len / (0.25 * plan_cell_)));
  bool left_start = false;  // the robot may stand in a closed cell (beside a curb): leaving it is fine
  std::int32_t prev = -1;
  for (int s = 0; s <= samples; ++s) {
    const Eigen::Vector2d q = from + d * (static_cast<double>(s) / samples);
    const int c = static_cast<int>(std::floor(q.x() / plan_cell_)) - pi0_;
    const int r = static_cast<int>(std::floor(q.y() / plan_cell_)) - pj0_;
    if (c < 0 || r < 0 || c >= ni_ || r >= nj_) return false;
    const std::int32_t k = r * ni_ + c;
    if (k == prev) continue;
    const std::uint8_t kind = kind_[k];
    if (kind == kObstacle) return false;
    if (kind == kClosed) {
      if (left_start) return false;
    } else {
      left_start = true;
      if (kind == kSeen && !(dirs_[k] >> move & 1u)) return false;
    }
    if (prev >= 0 && kind_[prev] != kClosed && kind != kClosed && !along_fall_line(prev, k, u.x(), u.y())) {
      return false;
    }
    prev = k;
  }
  return true;
}

}  // namespace ptinav
