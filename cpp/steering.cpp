// Stage 7 — steering from the PTI histogram (paper §6 and ref. [14]; docs/steering.md).
#include "ptinav/steering.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace ptinav {

namespace {

void require(bool ok, const char* field, const char* what) {
  if (!ok) throw std::invalid_argument(std::string("SteeringParams.") + field + ": " + what);
}

bool finite(double x) { return std::isfinite(x); }

double clamp_abs(double x, double limit) { return std::clamp(x, -limit, limit); }

// Sector of a heading in [0, 2π).
int sector_of_heading(double heading_rad, int sectors) {
  const int k = static_cast<int>(std::floor(wrap_2pi(heading_rad) / (kTwoPi / sectors)));
  return std::clamp(k, 0, sectors - 1);
}

}  // namespace

void validate(const SteeringParams& p) {
  require(p.sectors >= 1, "sectors", "must be >= 1");
  require(finite(p.threshold_low) && p.threshold_low >= 0.0, "threshold_low", "must be finite and >= 0");
  require(finite(p.threshold_high) && p.threshold_high >= p.threshold_low, "threshold_high",
          "must be finite and >= threshold_low");
  require(p.wide_valley_sectors >= 1, "wide_valley_sectors", "must be >= 1");
  require(finite(p.target_weight) && p.target_weight >= 0.0, "target_weight", "must be finite and >= 0");
  require(finite(p.yaw_weight) && p.yaw_weight >= 0.0, "yaw_weight", "must be finite and >= 0");
  require(finite(p.previous_weight) && p.previous_weight >= 0.0, "previous_weight",
          "must be finite and >= 0");
  // VFH+: μ1 > μ2 + μ3 keeps the robot goal-oriented.
  require(p.target_weight > p.yaw_weight + p.previous_weight, "target_weight",
          "must exceed yaw_weight + previous_weight");
  require(finite(p.max_speed_mps) && p.max_speed_mps > 0.0, "max_speed_mps", "must be finite and > 0");
  require(finite(p.stop_pti) && p.stop_pti > 0.0, "stop_pti", "must be finite and > 0");
  require(finite(p.max_turn_rate_radps) && p.max_turn_rate_radps > 0.0, "max_turn_rate_radps",
          "must be finite and > 0");
  require(finite(p.max_accel_mps2) && p.max_accel_mps2 > 0.0, "max_accel_mps2", "must be finite and > 0");
  require(finite(p.max_turn_accel_radps2) && p.max_turn_accel_radps2 > 0.0, "max_turn_accel_radps2",
          "must be finite and > 0");
  require(finite(p.heading_gain_per_s) && p.heading_gain_per_s > 0.0, "heading_gain_per_s",
          "must be finite and > 0");
  require(finite(p.turn_in_place_rad) && p.turn_in_place_rad > 0.0 && p.turn_in_place_rad <= kPi,
          "turn_in_place_rad", "must be in (0, π]");
  require(finite(p.pivot_speed_mps) && p.pivot_speed_mps >= 0.0, "pivot_speed_mps",
          "must be finite and >= 0");
  require(finite(p.goal_tolerance_m) && p.goal_tolerance_m > 0.0, "goal_tolerance_m",
          "must be finite and > 0");
  require(finite(p.slowdown_radius_m) && p.slowdown_radius_m >= 0.0, "slowdown_radius_m",
          "must be finite and >= 0");
  require(finite(p.max_climb_rad) && p.max_climb_rad >= 0.0 && p.max_climb_rad < kPi / 2, "max_climb_rad",
          "must be in [0, π/2)");
  require(finite(p.climb_hysteresis_rad) && p.climb_hysteresis_rad >= 0.0 &&
              p.climb_hysteresis_rad <= p.max_climb_rad,
          "climb_hysteresis_rad", "must be in [0, max_climb_rad]");
  require(finite(p.blocked_turn_rate_radps) && p.blocked_turn_rate_radps >= 0.0 &&
              p.blocked_turn_rate_radps <= p.max_turn_rate_radps,
          "blocked_turn_rate_radps", "must be in [0, max_turn_rate_radps]");
}

void update_binary_histogram(const Eigen::Ref<const Eigen::VectorXd>& h, double low, double high,
                             std::vector<std::uint8_t>& blocked) {
  if (blocked.size() != static_cast<std::size_t>(h.size())) blocked.assign(h.size(), 0);
  for (Eigen::Index k = 0; k < h.size(); ++k) {
    if (h[k] > high) {
      blocked[k] = 1;
    } else if (h[k] < low) {
      blocked[k] = 0;
    }  // between the thresholds: the sector keeps its state (hysteresis)
  }
}

std::vector<Valley> find_valleys(const std::vector<std::uint8_t>& blocked) {
  const int n = static_cast<int>(blocked.size());
  std::vector<Valley> valleys;
  int first_blocked = -1;
  for (int k = 0; k < n; ++k) {
    if (blocked[k]) {
      first_blocked = k;
      break;
    }
  }
  if (first_blocked < 0) {
    if (n > 0) valleys.push_back({0, n - 1});
    return valleys;
  }
  // Walk once around the circle starting after a blocked sector, so that a run of free
  // sectors through sector 0 is seen whole.
  int run_start = -1;
  for (int i = 1; i <= n; ++i) {
    const int k = (first_blocked + i) % n;
    if (!blocked[k]) {
      if (run_start < 0) run_start = k;
    } else if (run_start >= 0) {
      valleys.push_back({run_start, (k - 1 + n) % n});
      run_start = -1;
    }
  }
  std::sort(valleys.begin(), valleys.end(),
            [](const Valley& a, const Valley& b) { return a.start_sector < b.start_sector; });
  return valleys;
}

double climb_on_own_plane(const Pose& pose, double heading_rad) {
  // n = R_nb·e_z with R_nb = Rz(ψ)·Ry(θ)·Rx(φ) (docs/conventions.md); pitch on the plane at
  // heading ρ: θ(ρ) = atan2(n·f, n_z), f = (cos ρ, sin ρ, 0) (Eq. 15, exact); climbing is θ < 0.
  const double cr = std::cos(pose.roll), sr = std::sin(pose.roll);
  const double cp = std::cos(pose.pitch), sp = std::sin(pose.pitch);
  const double cy = std::cos(pose.yaw), sy = std::sin(pose.yaw);
  const double nx = cy * cr * sp + sy * sr;
  const double ny = sy * cr * sp - cy * sr;
  const double nz = cr * cp;
  return std::atan2(-(nx * std::cos(heading_rad) + ny * std::sin(heading_rad)), nz);
}

int valley_width(const Valley& v, int sectors) {
  return (v.end_sector - v.start_sector + sectors) % sectors + 1;
}

Steering::Steering(const SteeringParams& params) : params_(params) {
  validate(params_);
  reset();
}

void Steering::reset() {
  blocked_.assign(params_.sectors, 0);
  mask_.assign(params_.sectors, 0);
  guard_.assign(params_.sectors, 0);
  v_prev_ = 0.0;
  omega_prev_ = 0.0;
  heading_prev_ = 0.0;
  has_heading_prev_ = false;
}

SteeringCommand Steering::step(const Eigen::Ref<const Eigen::VectorXd>& h, const Pose& pose, double goal_x_m,
                               double goal_y_m, double dt_s, const ClearanceResult* clearance) {
  const SteeringParams& p = params_;
  const int n = p.sectors;
  if (h.size() != n) {
    throw std::invalid_argument("Steering::step: h has " + std::to_string(h.size()) + " sectors, expected " +
                                std::to_string(n));
  }
  if (!h.allFinite() || (h.array() < 0.0).any()) {
    throw std::invalid_argument("Steering::step: h must be finite and >= 0");
  }
  if (!(dt_s > 0.0) || !finite(dt_s))
    throw std::invalid_argument("Steering::step: dt_s must be finite and > 0");
  if (!finite(pose.x) || !finite(pose.y) || !finite(pose.yaw) || !finite(goal_x_m) || !finite(goal_y_m)) {
    throw std::invalid_argument("Steering::step: pose and goal must be finite");
  }
  if (clearance != nullptr && (clearance->blocked.size() != static_cast<std::size_t>(n) ||
                               clearance->free_m.size() != static_cast<std::size_t>(n))) {
    throw std::invalid_argument("Steering::step: the corridor check has the wrong number of sectors");
  }
  const double xi = kTwoPi / n;
  const double yaw = wrap_2pi(pose.yaw);

  SteeringCommand cmd;
  cmd.threshold_low = p.threshold_low;
  cmd.threshold_high = p.threshold_high;
  const double dx = goal_x_m - pose.x, dy = goal_y_m - pose.y;
  cmd.distance_to_goal_m = std::hypot(dx, dy);
  cmd.target_direction_rad = wrap_2pi(std::atan2(dy, dx));

  update_binary_histogram(h, p.threshold_low, p.threshold_high, blocked_);
  // Climb guard: block the sectors whose steeper border the robot could not climb on the
  // plane it stands on (its estimated attitude); a guarded sector is freed once its climb
  // is climb_hysteresis_rad below the limit. The guard has its own state, apart from the
  // PTI hysteresis: it says what the robot stands on now, not what lies ahead.
  mask_ = blocked_;
  if (p.max_climb_rad > 0.0 && finite(pose.roll) && finite(pose.pitch)) {
    for (int k = 0; k < n; ++k) {
      const double climb = std::max(climb_on_own_plane(pose, k * xi), climb_on_own_plane(pose, (k + 1) * xi));
      guard_[k] = climb > p.max_climb_rad || (guard_[k] && climb > p.max_climb_rad - p.climb_hysteresis_rad);
      if (guard_[k] && !mask_[k]) {
        mask_[k] = 1;
        ++cmd.climb_guard_sectors;
      }
    }
  }
  // Corridor check (stage 6b): a sector whose straight corridor is too short joins the
  // mask for this step; it has no state of its own, since it reads the map as it is.
  if (clearance != nullptr) {
    for (int k = 0; k < n; ++k) {
      if (clearance->blocked[k] && !mask_[k]) {
        mask_[k] = 1;
        ++cmd.clearance_sectors;
      }
    }
  }
  cmd.blocked_sectors = mask_;
  cmd.valleys = find_valleys(mask_);

  // Stop at the goal: an immediate stop, exempt from the acceleration limits.
  if (cmd.distance_to_goal_m <= p.goal_tolerance_m) {
    cmd.reached = true;
    cmd.heading_rad = yaw;
    cmd.heading_pti = h[sector_of_heading(yaw, n)];
    v_prev_ = omega_prev_ = 0.0;
    return cmd;
  }

  const double max_dv = p.max_accel_mps2 * dt_s;
  const double max_dw = p.max_turn_accel_radps2 * dt_s;

  // Nothing free: stop at once and turn slowly in place toward the least-blocked sector, so
  // that the scanner sweeps new ground; a turn in place keeps the footprint the TTA
  // already accounted for.
  if (cmd.valleys.empty()) {
    cmd.blocked = true;
    Eigen::Index k_min = 0;
    h.minCoeff(&k_min);
    cmd.heading_rad = wrap_2pi((static_cast<double>(k_min) + 0.5) * xi);
    cmd.heading_pti = h[k_min];
    const double w_des =
        clamp_abs(p.heading_gain_per_s * angle_diff(cmd.heading_rad, yaw), p.blocked_turn_rate_radps);
    cmd.omega_radps = std::clamp(w_des, omega_prev_ - max_dw, omega_prev_ + max_dw);
    if (clearance != nullptr && !clearance->pivot_free) {  // the turn would sweep unseen or rough ground
      cmd.omega_radps = 0.0;
      cmd.pivot_blocked = true;
    }
    cmd.v_mps = 0.0;
    v_prev_ = 0.0;
    omega_prev_ = cmd.omega_radps;
    return cmd;
  }

  // Candidate directions (VFH+): wide valleys offer their borders moved s_max/2 inside and
  // the target when it lies between those; narrow valleys their centre.
  const double half_wide = 0.5 * p.wide_valley_sectors * xi;
  const double previous = has_heading_prev_ ? heading_prev_ : yaw;
  double best_cost = std::numeric_limits<double>::infinity();
  int best_valley = -1;
  double best_heading = yaw;
  auto consider = [&](double c, int valley) {
    c = wrap_2pi(c);
    cmd.candidate_headings_rad.push_back(c);
    const double g = p.target_weight * std::abs(angle_diff(c, cmd.target_direction_rad)) +
                     p.yaw_weight * std::abs(angle_diff(c, yaw)) +
                     p.previous_weight * std::abs(angle_diff(c, previous));
    if (g < best_cost) {
      best_cost = g;
      best_valley = valley;
      best_heading = c;
    }
  };
  for (int i = 0; i < static_cast<int>(cmd.valleys.size()); ++i) {
    const Valley& v = cmd.valleys[i];
    const int width = valley_width(v, n);
    const double right = v.start_sector * xi;  // clockwise border of the valley
    if (width == n) {
      consider(cmd.target_direction_rad, i);  // every sector free
    } else if (width > p.wide_valley_sectors) {
      const double span = width * xi;
      consider(right + half_wide, i);
      consider(right + span - half_wide, i);
      const double offset = wrap_2pi(cmd.target_direction_rad - right);
      if (offset >= half_wide && offset <= span - half_wide) consider(cmd.target_direction_rad, i);
    } else {
      consider(right + 0.5 * width * xi, i);
    }
  }
  cmd.winning_valley = best_valley;
  cmd.winning_valley_start = cmd.valleys[best_valley].start_sector;
  cmd.winning_valley_end = cmd.valleys[best_valley].end_sector;
  cmd.heading_rad = best_heading;
  cmd.heading_pti = h[sector_of_heading(best_heading, n)];

  // Turn rate: proportional to the heading error, clamped, rate limited. A turn in place
  // waits until the robot has (nearly) stopped: braking straight keeps the yaw out of the
  // blocked sectors a pivot may have to sweep (the fall line of a steep ramp, Fig. 8).
  const double err = angle_diff(cmd.heading_rad, yaw);
  const bool pivot = std::abs(err) > p.turn_in_place_rad;
  double w_des = clamp_abs(p.heading_gain_per_s * err, p.max_turn_rate_radps);
  if (pivot && v_prev_ > p.pivot_speed_mps) w_des = 0.0;
  const double w =
      clamp_abs(std::clamp(w_des, omega_prev_ - max_dw, omega_prev_ + max_dw), p.max_turn_rate_radps);

  // Speed: falls as the PTI of the heading rises and as the turn rate grows; zero for a
  // large heading error (turn in place) and slowing down inside the slow-down radius.
  double v_des = p.max_speed_mps * (1.0 - std::min(cmd.heading_pti, p.stop_pti) / p.stop_pti) *
                 (1.0 - std::abs(w) / p.max_turn_rate_radps);
  if (pivot) v_des = 0.0;
  // Never along a blocked direction: with the yaw in a blocked sector the robot turns in
  // place toward the heading (VFH+ keeps the robot's motion out of blocked sectors).
  const int yaw_sector = sector_of_heading(yaw, n);
  if (mask_[yaw_sector]) v_des = 0.0;
  // Never farther than the corridor check has found clear along the yaw: v ≤ √(2·a·d),
  // so that braking at a_max stops the robot within d.
  if (clearance != nullptr) {
    cmd.free_distance_m = clearance->free_m[yaw_sector];
    v_des = std::min(v_des, std::sqrt(2.0 * p.max_accel_mps2 * cmd.free_distance_m));
  }
  if (p.slowdown_radius_m > 0.0) {
    v_des = std::min(v_des, p.max_speed_mps * cmd.distance_to_goal_m / p.slowdown_radius_m);
  }
  const double v = std::clamp(std::clamp(v_des, v_prev_ - max_dv, v_prev_ + max_dv), 0.0, p.max_speed_mps);
  double w_out = w;
  // A turn in place (or nearly: slower than pivot_speed_mps) sweeps the body's rear
  // corners around the RGC; the corridor check says whether that circle is seen and smooth.
  double v_out = v;
  if (clearance != nullptr && !clearance->pivot_free && v <= p.pivot_speed_mps && w_out != 0.0) {
    w_out = 0.0;  // and no creeping on: the robot wanted to turn, not to go straight
    v_out = 0.0;
    cmd.pivot_blocked = true;
  }

  cmd.v_mps = v_out;
  cmd.omega_radps = w_out;
  v_prev_ = v_out;
  omega_prev_ = w_out;
  heading_prev_ = cmd.heading_rad;
  has_heading_prev_ = true;
  return cmd;
}

}  // namespace ptinav
