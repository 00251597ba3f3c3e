#pragma once
/// @file route.hpp
/// Stage 8 — the route: a path to the goal over everything the map holds (docs/route.md).
///
/// The PTI and the steering (stages 6–7) look 4.4 m around the robot and steer at the
/// goal. A curb whose ramp lies 6 m to the side, a dead end between boxes, or a ramp too
/// steep to climb straight leaves them no valley toward the goal, and nothing in them
/// remembers what the map showed a minute ago. The route does: every `replan_period_s`
/// it lays a coarse grid of plan cells (`cell_factor` map cells square) over the whole
/// map, judges every plan cell from the map's own cells, and computes, by Dijkstra's
/// algorithm from the goal, the cost of the cheapest way from each plan cell to the
/// goal. Each cycle the steering's target becomes the point `lookahead_m` along that way
/// from the robot, so the reactive stages below still choose every motion, and the
/// corridor check (stage 6b) still vetoes every unsafe one.
///
/// A plan cell is
///   - an obstacle when a small patch (ClearanceParams::roughness_patch_half_size) centred
///     on any of its map cells leaves a residual σ/N above ClearanceParams::max_roughness_mm2
///     (a step), or when it is unseen and has stayed within `probe_radius_m` of the robot
///     for `probe_time_s` (ground the tilted scanner did not see from close by will not be
///     seen: the shadow behind a drop-off, a hole, the space past the world's edge);
///   - an obstacle when a map cell within the body's half width plus the safety margin of
///     its centre lies at a low step: across the cell's edge the mean heights of the two
///     cells on either side (five along the edge) differ by more than `max_step_m` beyond
///     what the slope outside them predicts — the 2–5 cm steps the roughness test does
///     not see, averaged over enough cells that the map's cell-to-cell noise does not
///     count; looked for within `low_step_radius_m` of the robot only, where the map is
///     dense (ground seen from 6–8 m away reads steps of a few centimetres that are not
///     there);
///   - an obstacle when it is level and borders a ramp cell (below) along a boundary
///     whose normal lies more than 45° off the ramp's fall line: a ramp's side, where a
///     side face, the wall of a ramp cut or a flare's curb line grows from nothing and
///     stays below what any height test sees for its first few centimetres (within
///     `low_step_radius_m` of the robot);
///   - closed to the robot's centre when it lies within the body's half width plus the
///     safety margin (VFH+'s r + d_s, ClearanceParams) of an obstacle cell;
///   - crossed in a direction only if the robot can hold some heading within half a
///     direction step of it on the cell's plane with roll and pitch both within
///     ClearanceParams::max_slope_deg (Eq. 15's slope, taken apart into roll and pitch):
///     a ramp too steep to climb straight is climbed along its diagonals;
///   - part of a ramp when steeper than `ramp_slope_deg`: a move between a ramp cell and a
///     level one must run within 45° of the ramp cell's fall line, so the route enters a
///     ramp at its foot and leaves it at its top, never over its sides, where a side face
///     or the wall of a ramp cut grows from nothing and stays below what the roughness
///     test sees for its first few centimetres;
///   - unseen (fewer than the patch's N_min seen cells): crossed at `unknown_cost` times
///     the length, so that the route prefers ground it knows and still explores.
/// Moves go to the 16 neighbours of the 5 × 5 stencil (the eight neighbours and the
/// eight knight's moves); a knight's move needs the two cells it passes free as well.
/// When no way leads from the robot to the goal for `give_up_s` the route is exhausted:
/// the robot stops and gives up.

#include <cstdint>
#include <unordered_map>
#include <vector>

#include <Eigen/Core>

#include "ptinav/clearance.hpp"
#include "ptinav/frames.hpp"
#include "ptinav/terrain_map.hpp"
#include "ptinav/traversability.hpp"

namespace ptinav {

/// Parameters of the route (docs/route.md). The obstacle and slope limits and the body's
/// size come from ClearanceParams: one definition for both stages.
struct RouteParams {
  bool enabled = false;          ///< false: the steering's target is the goal itself
  int cell_factor = 3;           ///< a plan cell is this many map cells square (0.24 m on 80 mm cells), 1 … 8
  double replan_period_s = 1.0;  ///< the cost field is computed anew this often [s]
  double unknown_cost = 3.0;     ///< an unseen plan cell costs this many times its length, ≥ 1
  double lookahead_m = 1.2;      ///< the steering's target lies this far along the route [m]
  double margin_m =
      1.5;  ///< the plan grid reaches this far beyond the map's seen cells, the robot and the goal [m]
  double max_extent_m = 100.0;  ///< the plan grid's side is at most this, centred on the robot [m]
  double probe_radius_m = 1.0;  ///< an unseen plan cell this near the robot's centre … [m]
  double probe_time_s = 8.0;    ///< … for this long (in all) becomes an obstacle [s]
  double give_up_s = 15.0;      ///< no way to the goal this long: the route is exhausted [s]
  double max_step_m = 0.02;     ///< a height change across a map cell's edge beyond what the slope predicts,
                                ///< larger than this, is a step [m]
  double low_step_radius_m = 4.0;  ///< low steps and ramps' sides are looked for this near the robot only:
                                   ///< farther, the map is too sparse and noisy [m]
  double ramp_slope_deg = 3.0;
  /// While a way leads to the goal, the PTI takes no cell farther than this from the
  /// robot: the route has judged what lies beyond (0: the PTI sees its whole window) [m]
  double pti_radius_m =
      2.0;  ///< a plan cell this steep is part of a ramp: entered and left along its fall line [deg]
};

/// Checks a parameter set; throws std::invalid_argument naming the bad field.
void validate(const RouteParams& params);

/// What the route says this cycle.
struct RouteState {
  bool has_route = false;            ///< a way leads from the robot to the goal
  bool exhausted = false;            ///< no way for RouteParams::give_up_s: give up
  Eigen::Vector2d target{0.0, 0.0};  ///< the steering's target (navigation frame) [m]
  double cost_m = 0.0;               ///< cost of the way from the robot (length, unseen cells weighed) [m]
  int plan_cells = 0;                ///< plan cells in the last grid
  int obstacle_cells = 0;            ///< obstacle plan cells in the last grid (probed ones included)
  int probed_cells = 0;              ///< plan cells made obstacles by the probe rule, so far
  double plan_s = 0.0;               ///< wall time of the last replan [s]
};

/// The route planner; one update per navigation cycle.
class RoutePlanner {
 public:
  /// @param params     the route's parameters
  /// @param clearance  limits and body size (the corridor check's)
  /// @param map_cell_m the terrain map's cell size [m]
  /// @param min_count_small  fewest seen cells of a small patch for a fit
  RoutePlanner(const RouteParams& params, const ClearanceParams& clearance, double map_cell_m,
               int min_count_small);

  /// A new task: forget the probes and the field.
  void reset(double goal_x_m, double goal_y_m);
  /// The goal moved: the field is recomputed at the next update.
  void set_goal(double goal_x_m, double goal_y_m);

  /// Probes the cells near the robot, replans when due, and gives the target.
  /// @param map   the terrain map
  /// @param pose  the robot's pose (navigation frame)
  /// @param t_s   time of the cycle [s]
  /// @param zone  the start's blind zone: never probed
  const RouteState& update(const TerrainMap& map, const Pose& pose, double t_s, const ClearZone& zone);

  const RouteState& state() const { return state_; }

  /// The plan grid of the last replan, for plots: plan cell (first_i + c, first_j + r) at
  /// row r, column c, each plan cell `plan_cell_m()` square.
  struct Grid {
    int first_i = 0, first_j = 0, cols = 0, rows = 0;
    std::vector<std::uint8_t> kind;  ///< 0 unseen, 1 seen, 2 obstacle, 3 closed to the robot's centre
    std::vector<float> cost_m;       ///< cost of the way to the goal (+inf: none) [m]
  };
  Grid grid() const { return Grid{pi0_, pj0_, ni_, nj_, kind_, cost_}; }
  double plan_cell_m() const { return plan_cell_; }

 private:
  // Whether the robot's centre drives the straight segment from → to (navigation frame)
  // through the plan cells as the way would: no obstacle, no closed cell once out of those
  // it starts in, sloped cells only in their allowed directions, ramps entered and left
  // within 45° of their fall line.
  bool visible(const Eigen::Vector2d& from, const Eigen::Vector2d& to) const;
  // Whether plan cell i is sloped (steeper than ramp_slope_deg, with a fall line).
  bool sloped(std::size_t i) const;
  // Whether a move in direction (dx, dy) between neighbouring plan cells a and b keeps
  // the ramp rule: between a ramp cell and a level one only within 45° of the ramp's fall
  // line, so that a ramp is entered at its foot and left at its top, never over its side.
  bool along_fall_line(std::size_t a, std::size_t b, double dx, double dy) const;
  void replan(const TerrainMap& map, const Pose& pose);
  void follow(const Pose& pose);
  std::int64_t key(int pi, int pj) const;
  bool plan_cell_unseen(const TerrainMap& map, int pi, int pj) const;

  RouteParams p_;
  ClearanceParams c_;
  double map_cell_ = 0.08;
  double plan_cell_ = 0.24;
  int min_small_ = 13;
  double goal_x_ = 0.0, goal_y_ = 0.0;
  bool goal_changed_ = true;
  double last_plan_t_ = 0.0;
  bool have_plan_ = false;
  bool have_t_ = false;
  double last_t_ = 0.0;
  double no_route_since_ = 0.0;
  bool no_route_ = false;
  // The grid of the last replan: plan cells (pi0 + c, pj0 + r), row-major.
  int pi0_ = 0, pj0_ = 0, ni_ = 0, nj_ = 0;
  std::vector<float> cost_;          // cost to the goal [m]; +inf: no way
  std::vector<std::int32_t> next_;   // index of the next plan cell toward the goal; −1 at the goal
  std::vector<std::uint8_t> kind_;   // 0 unseen, 1 seen, 2 obstacle, 3 closed (within r + d_s of one)
  std::vector<std::uint16_t> dirs_;  // allowed directions (bit d of 16) on seen cells
  std::vector<std::uint8_t> level_;  // 1: a seen cell flatter than half the ramp slope
  std::vector<float> fall_;          // (x, y) of the fall line of sloped cells, (0, 0) on level ones
  std::unordered_map<std::int64_t, float> probe_;  // time each unseen plan cell spent near the robot [s]
  PatchFitter small_;
  ElevationGrid elevation_;
  SeenGrid seen_;
  GridU8 seen_u8_;
  RouteState state_;
};

}  // namespace ptinav
