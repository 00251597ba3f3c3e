#pragma once
/// @file navigation_cycle.hpp
/// Stage 9 — one navigation cycle (paper §7.2): K scans (default 7, 93.3 ms) with their
/// timestamps → segment (Eqs. 1–10) → remove mixed pixels (§4.1) → register each scan at
/// its interpolated pose (Eqs. 11–14) → extract the local window S* → TI and PTI
/// (Eqs. 15–20) → steer (valleys → v, ω).
///
/// The cycle owns the pose estimator, the terrain map, the PTI histogram and the steering
/// state, so the simulator and the robot run the very same object. It knows nothing of
/// devices, files or Python.

#include <chrono>
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "ptinav/clearance.hpp"
#include "ptinav/frames.hpp"
#include "ptinav/mixed_pixel_filter.hpp"
#include "ptinav/polar_histogram.hpp"
#include "ptinav/pose_estimator.hpp"
#include "ptinav/route.hpp"
#include "ptinav/scan_segmenter.hpp"
#include "ptinav/search.hpp"
#include "ptinav/sensor_model.hpp"
#include "ptinav/steering.hpp"
#include "ptinav/terrain_map.hpp"
#include "ptinav/traversability.hpp"

namespace ptinav {

/// Row-major K × n block of per-scan, per-beam values.
using ScanBlockD = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
/// Row-major K × n block of per-scan, per-beam validity flags.
using ScanBlockMask = Eigen::Matrix<bool, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

/// Layout of one LMS 200 scan and the part of it the cycle uses (docs/conventions.md,
/// "Scanner mount and scan layout").
struct ScanLayout {
  int beams = 181;                            ///< values per scan (180°/1° variant)
  double first_bearing_rad = deg2rad(-90.0);  ///< bearing of value 0 (rightmost) [rad]
  double angular_step_rad = deg2rad(1.0);     ///< δ: bearing step [rad]
  int first_used_beam = 15;                   ///< first value used (paper: 151 central values)
  int last_used_beam = 165;                   ///< last value used, inclusive
  /// Time from one scan to the next [s]: the LMS 200's mirror turns at 75 Hz in its 180°/1°
  /// variant (TL p. 19; paper §4.2 and §7.2 round it to 13.3 ms). The nominal cycle period
  /// is scans_per_cycle of it (docs/conventions.md, "Scanner mount and scan layout").
  double scan_period_s = 1.0 / 75.0;
};

/// Every parameter of the navigation cycle, grouped by stage.
struct NavigationParams {
  int scans_per_cycle = 7;  ///< K: scans per cycle (paper: 7 × 13.3 ms = 93.3 ms; scan.scan_period_s)
  ScanLayout scan;
  MountParams mount;
  SegmenterParams segmenter;
  MixedPixelParams mixed_pixel;
  TerrainMapParams map;
  TraversabilityParams traversability;
  /// The navigator equalises the sectors' cell shares, pools each sector with its two
  /// neighbours and reads a sector seen in part by its seen part (docs/polar-histogram.md):
  /// the steering thresholds assume it.
  PolarHistogramParams histogram = [] {
    PolarHistogramParams p;
    p.equalize_sectors = true;
    p.pool_sectors = 1;
    p.known_weight_floor = 0.25;
    return p;
  }();
  ClearanceParams clearance;
  SteeringParams steering;
  SearchParams search;
  RouteParams route;  ///< with route.enabled the route sets the steering's target and the search rests
  PoseEstimatorParams pose;
};

/// Checks every group; throws std::invalid_argument naming the bad field.
void validate(const NavigationParams& params);

/// What one cycle did, for logs and plots.
struct CycleDiagnostics {
  double t_s = 0.0;              ///< time of the cycle (the last scan's timestamp) [s]
  Pose pose;                     ///< pose at t_s used for the window and steering
  int scans = 0;                 ///< scans registered
  int returns_used = 0;          ///< returns in the used field of view
  int returns_invalid = 0;       ///< flagged by the device or non-finite (Eqs. 1–10)
  int returns_isolated = 0;      ///< isolated points (Eqs. 1–10)
  int mixed_pixels_removed = 0;  ///< isolated points removed by reflectivity (§4.1)
  int returns_registered = 0;    ///< returns that updated the map (Eqs. 13–14)
  int inconsistent_hits = 0;     ///< returns that violated Δz_max (Eq. 12)
  int map_cells_removed = 0;     ///< cells reset by the certainty-assisted filter
  int map_cells_changed = 0;     ///< distinct cells changed over the cycle
  int pose_clamped = 0;          ///< scans whose pose lay outside the odometry history
  CellIndex rgc_cell;            ///< map cell of the RGC (window centre)
  Eigen::VectorXd histogram;     ///< PTI h_k (Eq. 20) [TI²·m]
  ClearanceResult clearance;     ///< the corridor check (stage 6b)
  int search_mode = 0;           ///< stage 8: 0 steering at the goal, 1 searching, 2 exhausted (gave up)
  int search_side = 0;           ///< +1: the search leg runs left of the goal's bearing, −1 right
  int search_legs = 0;           ///< search legs ended
  RouteState route;              ///< stage 8, the route (when RouteParams::enabled)
  // Wall time of each stage of this cycle (steady clock) [s].
  double preprocess_s = 0.0;  ///< segmentation + mixed-pixel filter, all scans
  double register_s = 0.0;    ///< pose interpolation + registration, all scans
  double window_s = 0.0;      ///< extraction of the local grid from the map
  double histogram_s = 0.0;   ///< TI + PTI + the corridor check
  double steering_s = 0.0;    ///< valleys, heading, v, ω
  double total_s = 0.0;       ///< the whole cycle
};

/// Result of one cycle: the motion command and the diagnostics.
struct CycleResult {
  SteeringCommand command;
  CycleDiagnostics diagnostics;
};

/// The navigation cycle of the paper's §7.2, one call per K scans.
class NavigationCycle {
 public:
  /// @throws std::invalid_argument for impossible parameters
  explicit NavigationCycle(const NavigationParams& params = NavigationParams());

  const NavigationParams& params() const { return params_; }

  /// Starts a task: the pose estimator at `start` at time `t_s`, an empty map, fresh
  /// steering state, and the goal (x, y) in the navigation frame [m]. The blind zone
  /// ahead of `start` (ClearanceParams::start_clear_length_m × 2·start_clear_half_width_m)
  /// counts as clear while it stays unseen: the robot's start precondition
  /// (docs/clearance.md).
  void reset(const Pose& start, double t_s, double goal_x_m, double goal_y_m);

  /// Moves the goal without touching the map [m].
  void set_goal(double goal_x_m, double goal_y_m);

  /// Odometry: one gyro sample (body rates [rad/s]) at t_s [s].
  void add_gyro(double t_s, const Eigen::Vector3d& body_rate_rad_s) { pose_.add_gyro(t_s, body_rate_rad_s); }
  /// Odometry: wheel travel (left, right) [m] since the previous sample, at t_s [s].
  void add_encoders(double t_s, double left_m, double right_m) { pose_.add_encoders(t_s, left_m, right_m); }

  /// Runs one cycle on K scans.
  ///
  /// @param scan_times_s K timestamps, increasing [s]
  /// @param ranges_m     K × beams ranges [m]
  /// @param reflectivity K × beams reflectivity [device units, 0 … 255]
  /// @param valid        K × beams device validity flags
  /// @return the command (within the steering limits) and the diagnostics
  /// @throws std::invalid_argument for wrong shapes or non-increasing times;
  ///         std::logic_error before reset()
  CycleResult run(const Eigen::Ref<const Eigen::VectorXd>& scan_times_s,
                  const Eigen::Ref<const ScanBlockD>& ranges_m,
                  const Eigen::Ref<const ScanBlockD>& reflectivity,
                  const Eigen::Ref<const ScanBlockMask>& valid);

  /// The terrain map built so far.
  const TerrainMap& map() const { return map_; }
  /// The pose estimator (for the latest pose, or poses at scan times).
  const PoseEstimator& pose_estimator() const { return pose_; }
  /// The PTI stage: the last window's polar TIs (the traversability map of Fig. 6).
  const PolarHistogram& histogram() const { return histogram_; }
  /// The route (stage 8) and its last plan grid.
  const RoutePlanner& route() const { return route_; }
  /// The last extracted grid (ws + 2L cells square, centred on the RGC) [m].
  const GridD& last_elevation_grid() const { return elevation_; }
  /// Seen flags of the last extracted grid.
  const GridU8& last_seen_grid() const { return seen_u8_; }
  /// Goal (x, y) in the navigation frame [m].
  Eigen::Vector2d goal() const { return {goal_x_, goal_y_}; }

 private:
  NavigationParams params_;
  PoseEstimator pose_;
  TerrainMap map_;
  PolarHistogram histogram_;
  Clearance clearance_;
  ClearZone start_zone_;
  Steering steering_;
  GoalSearch search_;
  RoutePlanner route_;
  double goal_x_ = 0.0;
  double goal_y_ = 0.0;
  bool started_ = false;
  bool have_previous_scan_ = false;
  Pose previous_scan_pose_;
  double previous_cycle_t_ = 0.0;
  bool have_previous_cycle_ = false;
  // Scratch buffers reused every cycle (no allocation on the hot path once warm).
  Eigen::VectorXd bearings_;
  Eigen::VectorXd ranges_used_;
  Eigen::VectorXd refl_used_;
  ScanMask valid_used_;
  Eigen::VectorXi labels_;
  ScanMask keep_;
  GridD elevation_;
  SeenGrid seen_;
  GridU8 seen_u8_;
  Eigen::VectorXd h_;
};

}  // namespace ptinav
