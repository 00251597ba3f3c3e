#pragma once
/// @file search.hpp
/// Stage 8 — progress, search and give-up (docs/search.md).
///
/// VFH+ steers toward the goal through the free valley that costs least. When a curb
/// blocks the way, that valley runs along the curb, and which way it runs is a near tie:
/// as the robot follows it, the goal's bearing swings behind the robot and the valley the
/// other way becomes the cheaper one, so the robot goes back and forth and, with no
/// memory, gives up where it began. The search gives the robot that memory:
///   - while the best distance to the goal keeps improving (by `progress_m` within
///     `stall_s`) the robot steers at the goal, as the paper's method does;
///   - once it stalls, the robot searches: it steers at a point far along the line
///     perpendicular to the goal's bearing at the stall, on the side it was already
///     heading, so it follows the obstacle in one direction;
///   - it goes back to the goal as soon as a free sector within `open_sector_rad` of the
///     goal's bearing opens (a ramp in the curb) or the best distance improves; a later
///     stall resumes the same leg where it was;
///   - a leg ends when the robot has gone `leg_m` along it, or gained nothing along it for
///     `stall_s` (a wall, a dead end); the second leg runs the other way, back past where
///     the search began and `leg_m` beyond it;
///   - when both legs have ended the search is exhausted: the robot stops and gives up.
/// Distances are the navigator's own (dead-reckoned, navigation frame).

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "ptinav/frames.hpp"

namespace ptinav {

/// Parameters of the search (docs/search.md).
struct SearchParams {
  bool enabled = false;     ///< false: always steer at the goal, never give up here
  double progress_m = 0.5;  ///< improvement of the best distance that counts as progress [m]
  double stall_s = 20.0;    ///< no progress this long starts the search, or ends a leg [s]
  double leg_m = 10.0;      ///< length of a search leg beyond where the search began [m]
  double open_sector_rad =
      deg2rad(30.0);  ///< a free sector this close to the goal's bearing ends a search leg for now [rad]
  double target_distance_m = 5.0;  ///< how far ahead along the leg the steering's target is put [m]
};

/// Checks a parameter set; throws std::invalid_argument naming the bad field.
void validate(const SearchParams& params);

/// What the search is doing.
enum class SearchMode : int { kToGoal = 0, kSearching = 1, kExhausted = 2 };

/// The search's state machine; one update per navigation cycle.
class GoalSearch {
 public:
  explicit GoalSearch(const SearchParams& params = {});

  /// A new task: the robot at (x, y) at t_s, the goal at (goal_x, goal_y) [m, s].
  void reset(double x_m, double y_m, double t_s, double goal_x_m, double goal_y_m);

  /// The goal moved: a fresh task toward (goal_x, goal_y), the search forgotten [m].
  void retarget(double goal_x_m, double goal_y_m);

  /// The point to steer at this cycle [m].
  Eigen::Vector2d target(const Pose& pose, double t_s);

  /// After the steering: `blocked` is the mask it used (1 = blocked), `sectors` long.
  void observe(const Pose& pose, double t_s, const std::vector<std::uint8_t>& blocked);

  SearchMode mode() const { return mode_; }
  int side() const { return side_; }  ///< +1: the leg runs left of the goal's bearing, −1 right
  int legs_done() const { return legs_done_; }
  bool exhausted() const { return mode_ == SearchMode::kExhausted; }

 private:
  void start_leg(const Pose& pose, double t_s);
  SearchParams p_;
  double goal_x_ = 0.0, goal_y_ = 0.0;
  double best_d_ = 0.0, t_best_ = 0.0;
  SearchMode mode_ = SearchMode::kToGoal;
  bool started_ = false;  // a search has begun (its origin and axis hold)
  int side_ = 1;
  int legs_done_ = 0;
  double origin_x_ = 0.0, origin_y_ = 0.0;   // where the search began
  double axis_ = 0.0;                        // bearing of the goal at the start of the search [rad]
  double best_along_ = 0.0, t_along_ = 0.0;  // the leg's progress along its direction
  double t_leg_ = 0.0;                       // when the leg (re)started
  double last_heading_ = 0.0;
};

}  // namespace ptinav
