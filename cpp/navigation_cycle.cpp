#include "ptinav/navigation_cycle.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace ptinav {

namespace {
using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}
// N_min of the corridor check's small patches (the route judges steps on the same ones).
int small_patch_min_count(const ClearanceParams& c) {
  TraversabilityParams small;
  small.patch_half_size = c.roughness_patch_half_size;
  return min_seen_cells(small);
}
}  // namespace

void validate(const NavigationParams& p) {
  auto fail = [](const std::string& what) { throw std::invalid_argument("NavigationParams." + what); };
  if (p.scans_per_cycle < 1) fail("scans_per_cycle: must be >= 1");
  const ScanLayout& s = p.scan;
  if (s.beams < 3) fail("scan.beams: must be >= 3");
  if (!(s.angular_step_rad > 0.0) || !std::isfinite(s.angular_step_rad))
    fail("scan.angular_step_rad: must be > 0");
  if (!std::isfinite(s.first_bearing_rad)) fail("scan.first_bearing_rad: must be finite");
  if (!(s.scan_period_s > 0.0) || !std::isfinite(s.scan_period_s))
    fail("scan.scan_period_s: must be finite and > 0");
  if (s.first_used_beam < 0 || s.last_used_beam >= s.beams || s.last_used_beam - s.first_used_beam < 2)
    fail("scan.first_used_beam/last_used_beam: need 0 <= first, first + 2 <= last < beams");
  if (std::abs(p.segmenter.angular_step_rad - s.angular_step_rad) > 1e-12)
    fail("segmenter.angular_step_rad: must equal scan.angular_step_rad");
  validate(p.segmenter);
  validate(p.mixed_pixel);
  validate(p.traversability);
  validate(p.histogram);
  validate(p.clearance);
  validate(p.steering);
  validate(p.search);
  validate(p.route);
  if (p.steering.sectors != p.histogram.sectors) fail("steering.sectors: must equal histogram.sectors");
}

NavigationCycle::NavigationCycle(const NavigationParams& params)
    : params_((validate(params), params)),
      pose_(params.pose),
      map_(params.map),
      histogram_(params.histogram, params.traversability),
      clearance_(params.clearance, params.histogram.sectors, params.histogram.window_size,
                 params.traversability.patch_half_size, params.map.cell_size_m),
      steering_(params.steering),
      search_(params.search),
      route_(params.route, params.clearance, params.map.cell_size_m,
             small_patch_min_count(params.clearance)) {
  const ScanLayout& s = params_.scan;
  const int used = s.last_used_beam - s.first_used_beam + 1;
  bearings_.resize(used);
  for (int k = 0; k < used; ++k) {
    bearings_[k] = s.first_bearing_rad + (s.first_used_beam + k) * s.angular_step_rad;
  }
  ranges_used_.resize(used);
  refl_used_.resize(used);
  valid_used_.resize(used);
  labels_.resize(used);
  keep_.resize(used);
  // The grid around S*: ws + 2L cells, so every window cell has a complete patch.
  const int grid = params_.histogram.window_size + 2 * params_.traversability.patch_half_size;
  elevation_.resize(grid, grid);
  seen_.resize(grid, grid);
  seen_u8_.resize(grid, grid);
  h_.setZero(params_.histogram.sectors);
  map_.set_filter_deferred(true);  // the certainty filter runs once per cycle
}

void NavigationCycle::reset(const Pose& start, double t_s, double goal_x_m, double goal_y_m) {
  pose_.reset(start, t_s);
  map_.clear();
  map_.set_filter_deferred(true);
  steering_.reset();
  set_goal(goal_x_m, goal_y_m);
  search_.reset(start.x, start.y, t_s, goal_x_m, goal_y_m);
  route_.reset(goal_x_m, goal_y_m);
  const ClearanceParams& c = params_.clearance;
  start_zone_.active = c.enabled && c.start_clear_length_m > 0.0;
  start_zone_.x_m = start.x;
  start_zone_.y_m = start.y;
  start_zone_.yaw_rad = start.yaw;
  start_zone_.length_m = c.start_clear_length_m;
  start_zone_.behind_m = c.start_clear_half_width_m;
  start_zone_.half_width_m = c.start_clear_half_width_m;
  started_ = true;
  have_previous_scan_ = false;
  have_previous_cycle_ = false;
}

void NavigationCycle::set_goal(double goal_x_m, double goal_y_m) {
  if (!std::isfinite(goal_x_m) || !std::isfinite(goal_y_m)) {
    throw std::invalid_argument("NavigationCycle: goal must be finite");
  }
  goal_x_ = goal_x_m;
  goal_y_ = goal_y_m;
  search_.retarget(goal_x_m, goal_y_m);
  route_.set_goal(goal_x_m, goal_y_m);
}

CycleResult NavigationCycle::run(const Eigen::Ref<const Eigen::VectorXd>& scan_times_s,
                                 const Eigen::Ref<const ScanBlockD>& ranges_m,
                                 const Eigen::Ref<const ScanBlockD>& reflectivity,
                                 const Eigen::Ref<const ScanBlockMask>& valid) {
  if (!started_) throw std::logic_error("NavigationCycle::run: call reset() first");
  const ScanLayout& s = params_.scan;
  const Eigen::Index k_scans = scan_times_s.size();
  if (k_scans < 1) throw std::invalid_argument("NavigationCycle::run: no scans");
  if (ranges_m.rows() != k_scans || reflectivity.rows() != k_scans || valid.rows() != k_scans ||
      ranges_m.cols() != s.beams || reflectivity.cols() != s.beams || valid.cols() != s.beams) {
    throw std::invalid_argument("NavigationCycle::run: scans must be K x " + std::to_string(s.beams) +
                                " with K = len(scan_times)");
  }
  for (Eigen::Index k = 0; k < k_scans; ++k) {
    if (!std::isfinite(scan_times_s[k]) || (k > 0 && scan_times_s[k] <= scan_times_s[k - 1])) {
      throw std::invalid_argument("NavigationCycle::run: scan times must be finite and increasing");
    }
  }

  const Clock::time_point t_start = Clock::now();
  CycleResult result;
  CycleDiagnostics& d = result.diagnostics;
  const int used = static_cast<int>(bearings_.size());

  for (Eigen::Index k = 0; k < k_scans; ++k) {
    ranges_used_ = ranges_m.row(k).segment(s.first_used_beam, used).transpose();
    refl_used_ = reflectivity.row(k).segment(s.first_used_beam, used).transpose();
    valid_used_ = valid.row(k).segment(s.first_used_beam, used).transpose();
    // Scan preprocessing (Eqs. 1–10, §4.1).
    Clock::time_point t0 = Clock::now();
    segment_scan(ranges_used_, valid_used_, params_.segmenter, labels_);
    const MixedPixelStats mp =
        filter_mixed_pixels(ranges_used_, refl_used_, labels_, params_.mixed_pixel, keep_);
    d.preprocess_s += seconds_since(t0);
    // Registration at the pose interpolated at the scan's timestamp (Eqs. 11–14).
    t0 = Clock::now();
    PoseQuery query = PoseQuery::kInterpolated;
    const Pose scan_pose = pose_.pose_at(scan_times_s[k], &query);
    if (query == PoseQuery::kBefore || query == PoseQuery::kAfter) ++d.pose_clamped;
    const Pose& previous = have_previous_scan_ ? previous_scan_pose_ : scan_pose;
    const RegistrationStats rs =
        map_.register_scan(scan_pose, previous, params_.mount, ranges_used_, bearings_, keep_);
    previous_scan_pose_ = scan_pose;
    have_previous_scan_ = true;
    d.register_s += seconds_since(t0);

    d.returns_used += used;
    d.returns_invalid += mp.invalid;
    d.returns_isolated += mp.isolated;
    d.mixed_pixels_removed += mp.removed;
    d.returns_registered += rs.returns_registered;
    d.inconsistent_hits += rs.inconsistent_hits;
    d.map_cells_removed += rs.cells_removed;
    d.map_cells_changed += rs.cells_changed;
    ++d.scans;
  }

  // The certainty-assisted filter (ref. [10]) on every cell the K scans touched.
  Clock::time_point t0 = Clock::now();
  d.map_cells_removed += map_.filter_pending();
  d.register_s += seconds_since(t0);

  // Local window S* around the RGC, with a margin of L cells for the patches.
  t0 = Clock::now();
  d.t_s = scan_times_s[k_scans - 1];
  d.pose = pose_.pose_at(d.t_s);
  d.rgc_cell = map_.cell_of(d.pose.x, d.pose.y);
  const int grid = static_cast<int>(elevation_.rows());
  map_.extract_window(d.rgc_cell.i, d.rgc_cell.j, grid, elevation_, seen_);
  seen_u8_ = seen_.cast<std::uint8_t>();
  d.window_s = seconds_since(t0);

  // TI and PTI (Eqs. 15–20), then steering toward the goal.
  t0 = Clock::now();
  const Eigen::Vector2d rgc = map_.cell_center(d.rgc_cell.i, d.rgc_cell.j);
  const double goal_distance = std::hypot(goal_x_ - rgc.x(), goal_y_ - rgc.y());
  // Stage 8, the route, first: it reads only the map.
  const bool routed = params_.route.enabled;
  if (routed) d.route = route_.update(map_, d.pose, d.t_s, start_zone_);
  // With the corridor check on, what lies beyond the goal takes no part in the PTI; with
  // the route on, nor what lies beyond pti_radius_m: the route has judged it.
  double pti_reach = params_.clearance.enabled ? goal_distance : std::numeric_limits<double>::infinity();
  if (routed && d.route.has_route && params_.route.pti_radius_m > 0.0) {
    pti_reach = std::min(pti_reach, params_.route.pti_radius_m);
  }
  histogram_.compute(elevation_, seen_u8_, params_.map.cell_size_m, h_, pti_reach);
  d.histogram = h_;
  clearance_.compute(elevation_, seen_u8_, histogram_.fitter(), min_seen_cells(params_.traversability),
                     params_.traversability.conventional, rgc.x(), rgc.y(), goal_distance, start_zone_,
                     d.clearance);
  d.histogram_s = seconds_since(t0);
  t0 = Clock::now();
  // The first cycle has no previous one: its step is K scan periods, the cycle's nominal
  // period (docs/navigation-cycle.md, "Decisions").
  const double scan_period = params_.scan.scan_period_s;
  const double dt = have_previous_cycle_ ? d.t_s - previous_cycle_t_ : params_.scans_per_cycle * scan_period;
  // Steer along the route, or at the goal or along a search leg (stage 8); at the goal
  // itself, the goal.
  const double to_goal = std::hypot(goal_x_ - d.pose.x, goal_y_ - d.pose.y);
  Eigen::Vector2d target;
  if (routed) {
    target = d.route.target;
  } else {
    target = search_.target(d.pose, d.t_s);
  }
  if (to_goal <= params_.steering.goal_tolerance_m) target = Eigen::Vector2d(goal_x_, goal_y_);
  result.command = steering_.step(h_, d.pose, target.x(), target.y(), dt > 0.0 ? dt : scan_period,
                                  params_.clearance.enabled ? &d.clearance : nullptr);
  if (!routed) search_.observe(d.pose, d.t_s, result.command.blocked_sectors);
  result.command.distance_to_goal_m = to_goal;
  const bool exhausted = routed ? d.route.exhausted : search_.exhausted();
  if (exhausted && !result.command.reached) {
    result.command.v_mps = result.command.omega_radps = 0.0;
    result.command.gave_up = true;
    steering_.stopped();
  }
  d.search_mode = static_cast<int>(search_.mode());
  d.search_side = search_.side();
  d.search_legs = search_.legs_done();
  d.steering_s = seconds_since(t0);
  previous_cycle_t_ = d.t_s;
  have_previous_cycle_ = true;
  d.total_s = seconds_since(t_start);
  return result;
}

}  // namespace ptinav
