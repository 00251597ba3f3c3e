// Stage 8 — progress, search and give-up (docs/search.md).
#include "ptinav/search.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace ptinav {

namespace {
void require(bool ok, const char* field, const char* what) {
  if (!ok) throw std::invalid_argument(std::string("SearchParams.") + field + ": " + what);
}
bool in(double x, double lo, double hi) { return std::isfinite(x) && x >= lo && x <= hi; }
// Sector of a bearing in [0, 2π), as the histogram numbers them (Eq. 19).
int sector_of(double bearing, int sectors) {
  const int k = static_cast<int>(std::floor(wrap_2pi(bearing) / (kTwoPi / sectors)));
  return k < 0 ? 0 : (k >= sectors ? sectors - 1 : k);
}
// A search leg that has just (re)started is not ended by an opening for this long [s]:
// the robot must first leave the place where it stalled.
constexpr double kSettleS = 5.0;
}  // namespace

void validate(const SearchParams& p) {
  require(in(p.progress_m, 0.01, 100.0), "progress_m", "must lie in [0.01, 100] m");
  require(in(p.stall_s, 0.5, 3600.0), "stall_s", "must lie in [0.5, 3600] s");
  require(in(p.leg_m, 0.5, 1000.0), "leg_m", "must lie in [0.5, 1000] m");
  require(in(p.open_sector_rad, 0.0, kPi), "open_sector_rad", "must lie in [0, π]");
  require(in(p.target_distance_m, 0.5, 100.0), "target_distance_m", "must lie in [0.5, 100] m");
}

GoalSearch::GoalSearch(const SearchParams& params) : p_(params) { validate(p_); }

void GoalSearch::reset(double x_m, double y_m, double t_s, double goal_x_m, double goal_y_m) {
  goal_x_ = goal_x_m;
  goal_y_ = goal_y_m;
  best_d_ = std::hypot(goal_x_m - x_m, goal_y_m - y_m);
  t_best_ = t_s;
  mode_ = SearchMode::kToGoal;
  started_ = false;
  side_ = 1;
  legs_done_ = 0;
  best_along_ = 0.0;
  t_along_ = t_s;
  last_heading_ = std::atan2(goal_y_m - y_m, goal_x_m - x_m);
}

void GoalSearch::retarget(double goal_x_m, double goal_y_m) {
  goal_x_ = goal_x_m;
  goal_y_ = goal_y_m;
  best_d_ = std::numeric_limits<double>::infinity();
  t_best_ = std::numeric_limits<double>::quiet_NaN();  // set at the next cycle
  mode_ = SearchMode::kToGoal;
  started_ = false;
  legs_done_ = 0;
}

void GoalSearch::start_leg(const Pose& pose, double t_s) {
  const double ux = std::cos(axis_ + side_ * kPi / 2), uy = std::sin(axis_ + side_ * kPi / 2);
  best_along_ = (pose.x - origin_x_) * ux + (pose.y - origin_y_) * uy;
  t_along_ = t_s;
  t_leg_ = t_s;
}

Eigen::Vector2d GoalSearch::target(const Pose& pose, double t_s) {
  const Eigen::Vector2d goal(goal_x_, goal_y_);
  if (!p_.enabled || mode_ == SearchMode::kExhausted) return goal;
  const double d = std::hypot(goal_x_ - pose.x, goal_y_ - pose.y);
  if (std::isnan(t_best_)) {  // just retargeted
    best_d_ = d;
    t_best_ = t_s;
  }
  if (d < best_d_ - p_.progress_m) {
    best_d_ = d;
    t_best_ = t_s;
  }
  if (mode_ == SearchMode::kToGoal) {
    if (t_s - t_best_ <= p_.stall_s) return goal;
    if (!started_) {  // a new search: its origin, axis and side
      started_ = true;
      origin_x_ = pose.x;
      origin_y_ = pose.y;
      axis_ = std::atan2(goal_y_ - pose.y, goal_x_ - pose.x);
      side_ = angle_diff(last_heading_, axis_) >= 0.0 ? 1 : -1;
    }
    mode_ = SearchMode::kSearching;
    start_leg(pose, t_s);  // a resumed leg keeps its direction; its stall clock starts anew
  }
  // Searching: along the leg, or on to the next one.
  const double ux = std::cos(axis_ + side_ * kPi / 2), uy = std::sin(axis_ + side_ * kPi / 2);
  const double along = (pose.x - origin_x_) * ux + (pose.y - origin_y_) * uy;
  if (along > best_along_ + p_.progress_m) {
    best_along_ = along;
    t_along_ = t_s;
  }
  if (along >= p_.leg_m || t_s - t_along_ > p_.stall_s) {
    if (++legs_done_ >= 2) {
      mode_ = SearchMode::kExhausted;
      return goal;
    }
    side_ = -side_;
    start_leg(pose, t_s);
    return target(pose, t_s);
  }
  return {pose.x + p_.target_distance_m * ux, pose.y + p_.target_distance_m * uy};
}

void GoalSearch::observe(const Pose& pose, double t_s, const std::vector<std::uint8_t>& blocked) {
  last_heading_ = pose.yaw;
  if (!p_.enabled || mode_ != SearchMode::kSearching || blocked.empty() || t_s - t_leg_ < kSettleS) return;
  // An opening toward the goal ends the leg for now: back to the goal (a later stall
  // resumes the leg where it is).
  const int n = static_cast<int>(blocked.size());
  const double bearing = std::atan2(goal_y_ - pose.y, goal_x_ - pose.x);
  const int k0 = sector_of(bearing, n);
  const int reach = static_cast<int>(std::floor(p_.open_sector_rad / (kTwoPi / n)));
  for (int i = -reach; i <= reach; ++i) {
    const int k = ((k0 + i) % n + n) % n;
    const int left = (k + 1) % n, right = (k + n - 1) % n;
    if (!blocked[k] && !blocked[left] && !blocked[right]) {  // three free sectors: a valley, not a sliver
      mode_ = SearchMode::kToGoal;
      t_best_ = t_s;  // the way to the goal gets its own stall time
      return;
    }
  }
}

}  // namespace ptinav
