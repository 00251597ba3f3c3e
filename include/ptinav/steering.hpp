#pragma once
/// @file steering.hpp
/// Stage 7 — steering from the PTI histogram: valleys → heading, v, ω (paper §6 and its
/// ref. [14], a VFH+-style method; docs/steering.md).
///
/// One step: (1) binary histogram with hysteresis — a sector becomes blocked when its
/// PTI rises above threshold_high, free when it falls below threshold_low, and otherwise
/// keeps its state; (2) candidate valleys are the circular runs of free sectors; (3) a
/// valley wider than s_max sectors offers the two directions s_max/2 sectors inside its
/// borders, plus the target direction when that lies between them; a narrower valley
/// offers its centre; (4) every candidate c costs
///   g(c) = μ1·Δ(c, target) + μ2·Δ(c, yaw) + μ3·Δ(c, previous heading)
/// and the cheapest one is the heading, its valley the winning valley; (5) ω turns the
/// robot toward the heading, v falls as the PTI of the heading rises and as |ω| grows;
/// both obey speed, acceleration and rate limits. The robot never drives along a
/// direction it holds blocked: with its own yaw in a blocked sector v → 0 and it turns in
/// place toward the heading. Before a large turn (heading error above turn_in_place_rad)
/// it brakes straight, then turns in place. The robot stops at the goal, and stops
/// (turning slowly in place toward the least-blocked sector) when no sector is free.
///
/// Directions are continuous: sector k spans bearings [k·ξ, (k+1)·ξ); a valley from
/// sector a to sector b (counter-clockwise, inclusive) spans [a·ξ, (b+1)·ξ).

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "ptinav/clearance.hpp"
#include "ptinav/frames.hpp"

namespace ptinav {

/// Parameters of the steering stage. The PTI thresholds are in the units of h (TI²·m)
/// and hold for the default window (55 cells of 80 mm) and TI parameters with
/// PolarHistogramParams::equalize_sectors on; docs/steering.md derives them and the
/// closed-loop evidence behind them (a window full of TI τ reads h ≈ 57.6 m·τ²: τ_low ↔ TI
/// 47.5, a 12.4° slope head-on; τ_high ↔ TI 50.2, 13.2°; a 12 cm curb within 2 m reads
/// ≥ 4.7e5, flat ground with 3 mm noise ≈ 150).
struct SteeringParams {
  int sectors = 72;                ///< n: sectors of the histogram
  double threshold_low = 1.3e5;    ///< τ_low: a blocked sector frees below this PTI [TI²·m]
  double threshold_high = 1.45e5;  ///< τ_high: a free sector blocks above this PTI [TI²·m]
  int wide_valley_sectors = 16;    ///< s_max: a valley wider than this is wide [sectors]
  double target_weight = 5.0;      ///< μ1: cost of turning away from the target [1/rad]
  double yaw_weight = 2.0;         ///< μ2: cost of turning away from the current yaw [1/rad]
  double previous_weight = 2.0;    ///< μ3: cost of changing the previous heading [1/rad]
  double max_speed_mps = 0.4;      ///< v_max [m/s]
  double stop_pti = 1.65e5;  ///< h_m: PTI of the heading at which v reaches 0 (a window full of 14°, the
                             ///< P3-DX grade limit) [TI²·m]
  double max_turn_rate_radps = deg2rad(40.0);     ///< ω_max [rad/s]
  double max_accel_mps2 = 0.3;                    ///< a_max: |Δv| ≤ a_max·dt [m/s²]
  double max_turn_accel_radps2 = deg2rad(100.0);  ///< α_max: |Δω| ≤ α_max·dt [rad/s²]
  double heading_gain_per_s = 1.5;                ///< k: ω = k·angle_diff(heading, yaw) before clamping [1/s]
  double turn_in_place_rad = deg2rad(60.0);       ///< heading error above which v → 0 [rad]
  /// A turn in place (heading error above turn_in_place_rad) starts only once the previous
  /// speed command has fallen to this; until then ω → 0, so the robot brakes straight
  /// instead of sweeping its yaw through directions it holds blocked [m/s]
  double pivot_speed_mps = 0.05;
  double goal_tolerance_m = 0.3;   ///< the goal counts as reached within this distance [m]
  double slowdown_radius_m = 0.8;  ///< v ≤ v_max·d/r within this distance d of the goal [m]
  double blocked_turn_rate_radps =
      deg2rad(10.0);  ///< in-place turn while nothing is free (0: just stop) [rad/s]
  /// Climb guard: on the plane the robot stands on (its estimated roll and pitch), a
  /// sector in which it would climb more steeply than this is blocked for the step — the
  /// tilted scanner sees little of a steep up-slope ahead, so the PTI alone learns late
  /// that the robot is already on one (0 disables) [rad]
  double max_climb_rad = deg2rad(12.5);
  /// A sector the climb guard blocked stays blocked until its climb falls this far below
  /// max_climb_rad: the caster on rough ground makes the attitude jitter by about a
  /// degree, which would otherwise make a sector near the limit flicker [rad]
  double climb_hysteresis_rad = deg2rad(1.0);
};

/// Checks a parameter set; throws std::invalid_argument naming the bad field.
void validate(const SteeringParams& params);

/// A candidate valley: sectors start … end counter-clockwise, inclusive (end < start when
/// it wraps through sector 0). With every sector free there is one valley (0, n−1).
struct Valley {
  int start_sector = 0;  ///< right border (clockwise-most free sector)
  int end_sector = 0;    ///< left border (counter-clockwise-most free sector)
};

/// One steering decision plus what a plot needs to show it.
struct SteeringCommand {
  double v_mps = 0.0;                 ///< linear velocity command, 0 … v_max [m/s]
  double omega_radps = 0.0;           ///< turn rate command, counter-clockwise positive [rad/s]
  double heading_rad = 0.0;           ///< chosen heading in [0, 2π) (the current yaw when stopped) [rad]
  double target_direction_rad = 0.0;  ///< bearing of the goal from the robot in [0, 2π) [rad]
  double distance_to_goal_m = 0.0;    ///< [m]
  double heading_pti = 0.0;           ///< h of the sector holding the heading [TI²·m]
  bool reached = false;               ///< within goal_tolerance_m: v = ω = 0
  bool blocked = false;               ///< no free sector: v = 0
  bool gave_up = false;               ///< the search (stage 8) is exhausted: v = ω = 0, the task has failed
  int winning_valley = -1;            ///< index into `valleys`, −1 when none
  int winning_valley_start = -1;      ///< start sector of the winning valley, −1 when none
  int winning_valley_end = -1;        ///< end sector of the winning valley, −1 when none
  std::vector<Valley> valleys;        ///< all candidate valleys, in order of their start sector
  std::vector<std::uint8_t>
      blocked_sectors;          ///< binary histogram after hysteresis and the climb guard: 1 = blocked
  int climb_guard_sectors = 0;  ///< sectors the climb guard blocked (that the PTI left free)
  int clearance_sectors = 0;    ///< sectors the corridor check blocked (that the PTI and the guard left free)
  double free_distance_m = -1.0;  ///< the corridor check's free distance along the yaw (−1: no check) [m]
  bool pivot_blocked = false;     ///< a turn in place was held back: its circle is unseen or rough (stage 6b)
  std::vector<double> candidate_headings_rad;  ///< every candidate direction considered [rad]
  double threshold_low = 0.0;                  ///< τ_low used [TI²·m]
  double threshold_high = 0.0;                 ///< τ_high used [TI²·m]
};

/// Binary histogram with hysteresis (in place): blocked[k] = 1 if h[k] > high, 0 if
/// h[k] < low, unchanged otherwise.
void update_binary_histogram(const Eigen::Ref<const Eigen::VectorXd>& h, double low, double high,
                             std::vector<std::uint8_t>& blocked);

/// Circular runs of free sectors (blocked[k] == 0), ordered by start sector. A run that
/// wraps through sector 0 is one valley; all sectors free gives the single valley (0, n−1).
std::vector<Valley> find_valleys(const std::vector<std::uint8_t>& blocked);

/// The climb guard: the grade [rad] a robot with attitude (roll, pitch, yaw) would climb
/// heading `heading_rad` on the plane it stands on, atan2(−n·f, n_z) with n its body z
/// axis (the pitch of docs/traversability.md, sign flipped: climbing is positive,
/// descending negative).
double climb_on_own_plane(const Pose& pose, double heading_rad);

/// Number of sectors of a valley.
int valley_width(const Valley& v, int sectors);

/// VFH+-style steering with state (hysteresis mask, previous heading and command).
class Steering {
 public:
  explicit Steering(const SteeringParams& params = {});

  /// One decision.
  /// @param h        PTI histogram, `sectors` finite values ≥ 0 [TI²·m]
  /// @param pose     robot pose (x, y, yaw are used)
  /// @param goal_x_m, goal_y_m  goal in the navigation frame [m]
  /// @param dt_s     time since the previous step (> 0) [s]
  /// @param clearance  the corridor check of this step (stage 6b), or null: its blocked
  ///                   sectors join the mask, and v is held to what stops the robot within
  ///                   the free distance along its yaw, √(2·a_max·d)
  /// @throws std::invalid_argument on a wrong histogram or dt
  SteeringCommand step(const Eigen::Ref<const Eigen::VectorXd>& h, const Pose& pose, double goal_x_m,
                       double goal_y_m, double dt_s, const ClearanceResult* clearance = nullptr);

  /// Forgets the hysteresis state, the previous heading and the previous command.
  void reset();
  /// The robot was stopped outside the steering: the previous command is (0, 0).
  void stopped() { v_prev_ = omega_prev_ = 0.0; }

  const SteeringParams& params() const { return params_; }
  /// The previous command's (v, ω), the base of the acceleration limits.
  double last_v_mps() const { return v_prev_; }
  double last_omega_radps() const { return omega_prev_; }

 private:
  SteeringParams params_;
  std::vector<std::uint8_t> blocked_;  // hysteresis state (PTI only)
  std::vector<std::uint8_t> mask_;     // this step's blocked sectors: blocked_ plus the climb guard
  std::vector<std::uint8_t> guard_;    // climb-guard state (its own hysteresis)
  double v_prev_ = 0.0;
  double omega_prev_ = 0.0;
  double heading_prev_ = 0.0;
  bool has_heading_prev_ = false;
};

}  // namespace ptinav
