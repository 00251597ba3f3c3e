#include "ptinav/pose_estimator.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace ptinav {

namespace {

// Longest step of the attitude integration [s]; longer gyro intervals are split, with the
// body rate interpolated linearly across them.
constexpr double kMaxStep = 0.01;
constexpr int kMaxSubsteps = 1000;

// ZYX kinematic equations: Euler-angle rates (φ̇, θ̇, ψ̇) from body rates ω.
// |cos θ| is kept away from 0; a wheeled robot is never near θ = ±90°.
Eigen::Vector3d euler_rates(double roll, double pitch, const Eigen::Vector3d& w) {
  const double sr = std::sin(roll), cr = std::cos(roll);
  double cp = std::cos(pitch);
  if (std::abs(cp) < 1e-9) cp = std::copysign(1e-9, cp);
  const double tp = std::sin(pitch) / cp;
  const double q = w.y() * sr + w.z() * cr;
  return Eigen::Vector3d(w.x() + q * tp, w.y() * cr - w.z() * sr, q / cp);
}

Eigen::Vector3d body_x_axis(double roll, double pitch, double yaw) {
  Pose p;
  p.roll = roll;
  p.pitch = pitch;
  p.yaw = yaw;
  return rotation_nb(p).col(0);
}

int rank(PoseQuery q) {
  switch (q) {
    case PoseQuery::kInterpolated: return 0;
    case PoseQuery::kExtrapolated: return 1;
    default: return 2;
  }
}

}  // namespace

PoseEstimator::PoseEstimator(const PoseEstimatorParams& params) : params_(params) {
  if (!(std::isfinite(params_.history_s) && params_.history_s > 0.0)) {
    throw std::invalid_argument("PoseEstimatorParams.history_s must be > 0");
  }
  if (!(std::isfinite(params_.max_extrapolation_s) && params_.max_extrapolation_s >= 0.0)) {
    throw std::invalid_argument("PoseEstimatorParams.max_extrapolation_s must be >= 0");
  }
}

void PoseEstimator::require_started(const char* who) const {
  if (!started_) {
    throw std::logic_error(std::string("PoseEstimator::") + who + ": call reset() first");
  }
}

void PoseEstimator::reset(const Pose& pose, double t_s) {
  if (!(std::isfinite(t_s) && std::isfinite(pose.x) && std::isfinite(pose.y) && std::isfinite(pose.z) &&
        std::isfinite(pose.roll) && std::isfinite(pose.pitch) && std::isfinite(pose.yaw))) {
    throw std::invalid_argument("PoseEstimator::reset: pose and time must be finite");
  }
  started_ = true;
  gyro_t_ = t_s;
  enc_t_ = t_s;
  have_rate_ = false;
  gyro_rate_.setZero();
  attitude_ = Attitude{t_s, wrap_pi(pose.roll), pose.pitch, wrap_2pi(pose.yaw)};
  position_ << pose.x, pose.y, pose.z;
  distance_m_ = 0.0;
  attitudes_.assign(1, attitude_);
  positions_.assign(1, Position{t_s, position_});
}

void PoseEstimator::add_gyro(double t_s, const Eigen::Vector3d& body_rate_rad_s) {
  require_started("add_gyro");
  if (!std::isfinite(t_s) || !body_rate_rad_s.allFinite()) {
    throw std::invalid_argument("PoseEstimator::add_gyro: time and rates must be finite");
  }
  if (!have_rate_ && t_s == gyro_t_) {
    // A sample exactly at the reset time only gives the rate to start from.
    gyro_rate_ = body_rate_rad_s;
    have_rate_ = true;
    return;
  }
  if (!(t_s > gyro_t_)) {
    throw std::invalid_argument("PoseEstimator::add_gyro: timestamp " + std::to_string(t_s) +
                                " s is not after the previous gyro sample (" + std::to_string(gyro_t_) +
                                " s)");
  }
  // Rate linear between the previous sample and this one; the first interval after a
  // reset holds this sample's rate.
  const Eigen::Vector3d w0 = have_rate_ ? gyro_rate_ : body_rate_rad_s;
  const Eigen::Vector3d& w1 = body_rate_rad_s;
  const double dt_total = t_s - gyro_t_;
  const int steps = std::min(kMaxSubsteps, std::max(1, static_cast<int>(std::ceil(dt_total / kMaxStep))));
  const double h = dt_total / steps;
  Eigen::Vector3d e(attitude_.roll, attitude_.pitch, attitude_.yaw);
  for (int s = 0; s < steps; ++s) {
    const double fa = static_cast<double>(s) / steps;
    const double fm = (s + 0.5) / steps;
    const Eigen::Vector3d wa = w0 + fa * (w1 - w0);
    const Eigen::Vector3d wm = w0 + fm * (w1 - w0);
    // Explicit midpoint rule on the ZYX kinematic equations.
    const Eigen::Vector3d k1 = euler_rates(e.x(), e.y(), wa);
    const Eigen::Vector3d e_mid = e + 0.5 * h * k1;
    e += h * euler_rates(e_mid.x(), e_mid.y(), wm);
  }
  attitude_ = Attitude{t_s, wrap_pi(e.x()), e.y(), wrap_2pi(e.z())};
  gyro_t_ = t_s;
  gyro_rate_ = body_rate_rad_s;
  have_rate_ = true;
  attitudes_.push_back(attitude_);
  prune();
}

void PoseEstimator::add_encoders(double t_s, double left_m, double right_m) {
  require_started("add_encoders");
  if (!std::isfinite(t_s) || !std::isfinite(left_m) || !std::isfinite(right_m)) {
    throw std::invalid_argument("PoseEstimator::add_encoders: time and travel must be finite");
  }
  if (!(t_s > enc_t_)) {
    throw std::invalid_argument("PoseEstimator::add_encoders: timestamp " + std::to_string(t_s) +
                                " s is not after the previous encoder sample (" + std::to_string(enc_t_) +
                                " s)");
  }
  const double ds = 0.5 * (left_m + right_m);
  const Attitude a = attitude_at(enc_t_, nullptr);
  const Attitude b = attitude_at(t_s, nullptr);
  const Attitude m = attitude_at(0.5 * (enc_t_ + t_s), nullptr);
  const Eigen::Vector3d xa = body_x_axis(a.roll, a.pitch, a.yaw);
  const Eigen::Vector3d xb = body_x_axis(b.roll, b.pitch, b.yaw);
  // Chord of an arc: the travel ds along a path whose tangent turns by Δ spans
  // ds·sin(Δ/2)/(Δ/2) in the direction of the middle tangent.
  const double turn = std::atan2(xa.cross(xb).norm(), xa.dot(xb));
  const double half = 0.5 * turn;
  const double chord = half < 1e-6 ? 1.0 - half * half / 6.0 : std::sin(half) / half;
  position_ += ds * chord * body_x_axis(m.roll, m.pitch, m.yaw);
  distance_m_ += ds;
  enc_t_ = t_s;
  positions_.push_back(Position{t_s, position_});
  prune();
}

void PoseEstimator::prune() {
  // The horizon counts back from the time up to which both streams are known, so a
  // stream that lags the other still finds the samples it needs. Keep one sample older
  // than the horizon so that the horizon itself interpolates. A stream that stalls is
  // bounded by kMaxHistorySamples instead.
  const double cutoff = std::min(gyro_t_, enc_t_) - params_.history_s;
  while (attitudes_.size() > 2 && (attitudes_[1].t <= cutoff || attitudes_.size() > kMaxHistorySamples)) {
    attitudes_.pop_front();
  }
  while (positions_.size() > 2 && (positions_[1].t <= cutoff || positions_.size() > kMaxHistorySamples)) {
    positions_.pop_front();
  }
}

Pose PoseEstimator::pose() const {
  Pose p;
  p.x = position_.x();
  p.y = position_.y();
  p.z = position_.z();
  p.roll = attitude_.roll;
  p.pitch = attitude_.pitch;
  p.yaw = attitude_.yaw;
  return p;
}

PoseEstimator::Attitude PoseEstimator::attitude_at(double t, PoseQuery* status) const {
  const Attitude& first = attitudes_.front();
  const Attitude& last = attitudes_.back();
  if (t < first.t) {
    if (status != nullptr) *status = PoseQuery::kBefore;
    return first;
  }
  if (t > last.t) {
    const double dt = std::min(t - last.t, params_.max_extrapolation_s);
    if (status != nullptr) {
      *status = (t - last.t <= params_.max_extrapolation_s) ? PoseQuery::kExtrapolated : PoseQuery::kAfter;
    }
    if (dt <= 0.0) return last;
    // Hold the newest body rate through the kinematic equations (first order).
    const Eigen::Vector3d r = euler_rates(last.roll, last.pitch, gyro_rate_);
    return Attitude{t, wrap_pi(last.roll + dt * r.x()), last.pitch + dt * r.y(),
                    wrap_2pi(last.yaw + dt * r.z())};
  }
  if (status != nullptr) *status = PoseQuery::kInterpolated;
  const auto it = std::upper_bound(attitudes_.begin(), attitudes_.end(), t,
                                   [](double v, const Attitude& s) { return v < s.t; });
  if (it == attitudes_.end()) return last;  // t == last.t
  const Attitude& b = *it;
  const Attitude& a = *(it - 1);
  const double f = (t - a.t) / (b.t - a.t);
  return Attitude{t, wrap_pi(a.roll + f * angle_diff(b.roll, a.roll)), a.pitch + f * (b.pitch - a.pitch),
                  wrap_2pi(a.yaw + f * angle_diff(b.yaw, a.yaw))};
}

Eigen::Vector3d PoseEstimator::position_at(double t, PoseQuery* status) const {
  const Position& first = positions_.front();
  const Position& last = positions_.back();
  if (t < first.t) {
    if (status != nullptr) *status = PoseQuery::kBefore;
    return first.p;
  }
  if (t > last.t) {
    const double dt = std::min(t - last.t, params_.max_extrapolation_s);
    if (status != nullptr) {
      *status = (t - last.t <= params_.max_extrapolation_s) ? PoseQuery::kExtrapolated : PoseQuery::kAfter;
    }
    if (dt <= 0.0 || positions_.size() < 2) return last.p;
    // The velocity of the newest encoder interval, held.
    const Position& prev = positions_[positions_.size() - 2];
    return last.p + dt * (last.p - prev.p) / (last.t - prev.t);
  }
  if (status != nullptr) *status = PoseQuery::kInterpolated;
  const auto it = std::upper_bound(positions_.begin(), positions_.end(), t,
                                   [](double v, const Position& s) { return v < s.t; });
  if (it == positions_.end()) return last.p;
  const Position& b = *it;
  const Position& a = *(it - 1);
  const double f = (t - a.t) / (b.t - a.t);
  return a.p + f * (b.p - a.p);
}

Pose PoseEstimator::pose_at(double t_s, PoseQuery* status) const {
  require_started("pose_at");
  if (!std::isfinite(t_s)) {
    throw std::invalid_argument("PoseEstimator::pose_at: time must be finite");
  }
  PoseQuery sa = PoseQuery::kInterpolated, sp = PoseQuery::kInterpolated;
  const Attitude a = attitude_at(t_s, &sa);
  const Eigen::Vector3d p = position_at(t_s, &sp);
  if (status != nullptr) *status = rank(sp) > rank(sa) ? sp : sa;
  Pose out;
  out.x = p.x();
  out.y = p.y();
  out.z = p.z();
  out.roll = a.roll;
  out.pitch = a.pitch;
  out.yaw = a.yaw;
  return out;
}

double PoseEstimator::earliest_time() const {
  require_started("earliest_time");
  return std::max(attitudes_.front().t, positions_.front().t);
}

double PoseEstimator::latest_time() const {
  require_started("latest_time");
  return std::min(gyro_t_, enc_t_);
}

}  // namespace ptinav
