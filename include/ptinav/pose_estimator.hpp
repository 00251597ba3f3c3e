#pragma once
/// @file pose_estimator.hpp
/// Pose from the 3-axis gyro and the wheel encoders by 3-D dead reckoning (paper §2).
///
/// Attitude: the ZYX Euler angles of R_nb = Rz(ψ)·Ry(θ)·Rx(φ) (docs/conventions.md)
/// integrated from the gyro's body rates ω = (ωx, ωy, ωz) through the ZYX kinematic equations
///   φ̇ = ωx + (ωy sin φ + ωz cos φ) tan θ,
///   θ̇ = ωy cos φ − ωz sin φ,
///   ψ̇ = (ωy sin φ + ωz cos φ) / cos θ,
/// by the explicit midpoint rule (second order) with the rate linear between samples.
/// Position: the mean wheel travel of each encoder interval along the body x axis at the
/// interval's middle, rotated into n, so climbing a ramp raises z. See
/// docs/pose-estimator.md.

#include <cstddef>
#include <deque>

#include <Eigen/Core>

#include "ptinav/frames.hpp"

namespace ptinav {

/// Most samples kept per stream, whatever history_s says (bounds the memory when one
/// stream stalls while the other goes on): 65536 gyro samples are 655 s at 100 Hz.
inline constexpr std::size_t kMaxHistorySamples = 65536;

/// Parameters of the dead-reckoning pose estimator.
struct PoseEstimatorParams {
  double history_s = 3.0;            ///< history kept for pose_at before latest_time() [s], > 0
  double max_extrapolation_s = 0.0;  ///< pose_at beyond the newest sample extrapolates at
                                     ///< constant rate for at most this long, then
                                     ///< clamps [s]; 0 = always clamp
};

/// How pose_at answered a query time.
enum class PoseQuery {
  kInterpolated,  ///< inside the history: linear interpolation between two samples
  kBefore,        ///< older than the history: clamped to its oldest samples
  kAfter,         ///< newer than the newest sample: clamped to it
  kExtrapolated,  ///< newer than the newest sample, within max_extrapolation_s
};

/// Dead reckoning of the robot pose from gyro body rates and wheel-encoder travel.
///
/// The gyro and the encoders are two independent streams, each with strictly increasing
/// timestamps; they may arrive interleaved in any order with respect to each other.
class PoseEstimator {
 public:
  /// Creates an estimator that waits for reset(); throws std::invalid_argument for
  /// impossible parameters.
  explicit PoseEstimator(const PoseEstimatorParams& params = PoseEstimatorParams());

  /// The parameters the estimator was built with.
  const PoseEstimatorParams& params() const { return params_; }

  /// Starts (or restarts) dead reckoning at `pose` at time `t_s`; clears the history.
  /// @throws std::invalid_argument for a non-finite pose or time
  void reset(const Pose& pose, double t_s);

  /// True once reset() has been called.
  bool started() const { return started_; }

  /// Adds one gyro sample: body angular rates (about body x, y, z) [rad/s] at `t_s` [s].
  ///
  /// The attitude is integrated from the previous gyro sample (or from the reset time,
  /// with this sample's rate held, for the first one).
  /// @throws std::logic_error before reset(); std::invalid_argument for a non-finite
  ///         sample or a time not after the previous gyro sample (or before the reset)
  void add_gyro(double t_s, const Eigen::Vector3d& body_rate_rad_s);

  /// Adds one encoder sample: travel of the left and right wheels [m] since the previous
  /// encoder sample (or since the reset), at `t_s` [s].
  ///
  /// The mean travel moves the body origin along the body x axis at the middle of the
  /// interval, shortened by the chord factor sinc(Δ/2) of the turn Δ of that axis over the
  /// interval (exact for an arc of constant curvature).
  /// @throws std::logic_error before reset(); std::invalid_argument for a non-finite
  ///         sample or a time not after the previous encoder sample (or before the reset)
  void add_encoders(double t_s, double left_m, double right_m);

  /// Latest estimate: attitude at the newest gyro sample, position at the newest encoder
  /// sample (each at the reset values until its stream delivers).
  Pose pose() const;

  /// Pose at time `t_s` from the history: attitude and position are each interpolated
  /// linearly between their samples (roll and yaw through their wrap-around, yaw in
  /// [0, 2π)). Outside a stream's history the value is clamped to its end sample (or,
  /// after the newest sample and within max_extrapolation_s, extrapolated).
  ///
  /// @param t_s     query time [s]
  /// @param status  optional out: how the query was answered (the worse of the two
  ///                streams: kBefore or kAfter over kExtrapolated over kInterpolated)
  /// @throws std::logic_error before reset(); std::invalid_argument for a non-finite t
  Pose pose_at(double t_s, PoseQuery* status = nullptr) const;

  /// Oldest time at which both streams have history [s].
  double earliest_time() const;
  /// Newest time up to which both streams have data [s]: min of the newest gyro and the
  /// newest encoder sample times.
  double latest_time() const;
  /// Time of the newest gyro sample (the reset time before the first) [s].
  double last_gyro_time() const { return gyro_t_; }
  /// Time of the newest encoder sample (the reset time before the first) [s].
  double last_encoder_time() const { return enc_t_; }
  /// Total mean wheel travel since the reset [m] (signed: backwards is negative).
  double distance_travelled() const { return distance_m_; }

 private:
  struct Attitude {
    double t, roll, pitch, yaw;
  };
  struct Position {
    double t;
    Eigen::Vector3d p;
  };

  void require_started(const char* who) const;
  Attitude attitude_at(double t_s, PoseQuery* status) const;
  Eigen::Vector3d position_at(double t_s, PoseQuery* status) const;
  void prune();

  PoseEstimatorParams params_;
  bool started_ = false;
  // Gyro stream state.
  double gyro_t_ = 0.0;
  Eigen::Vector3d gyro_rate_ = Eigen::Vector3d::Zero();
  bool have_rate_ = false;
  Attitude attitude_{0.0, 0.0, 0.0, 0.0};
  // Encoder stream state.
  double enc_t_ = 0.0;
  Eigen::Vector3d position_ = Eigen::Vector3d::Zero();
  double distance_m_ = 0.0;
  // Histories, oldest first.
  std::deque<Attitude> attitudes_;
  std::deque<Position> positions_;
};

}  // namespace ptinav
