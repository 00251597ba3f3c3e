#pragma once
/// @file frames.hpp
/// Frame and angle conventions shared by every stage (docs/conventions.md): ROS REP-103/REP-105,
/// x forward, y left, z up, right-handed; lengths in metres, angles in radians.

#include <cmath>

#include <Eigen/Geometry>

namespace ptinav {

inline constexpr double kPi = 3.14159265358979323846;
inline constexpr double kTwoPi = 2.0 * kPi;

/// Degrees to radians.
constexpr double deg2rad(double deg) { return deg * kPi / 180.0; }
/// Radians to degrees.
constexpr double rad2deg(double rad) { return rad * 180.0 / kPi; }

/// Angle wrapped into [0, 2π) [rad]: the range of headings and yaw (docs/conventions.md).
inline double wrap_2pi(double a) {
  double w = std::fmod(a, kTwoPi);
  if (w < 0.0) w += kTwoPi;
  return (w >= kTwoPi) ? 0.0 : w;
}

/// Angle wrapped into [-π, π) [rad].
inline double wrap_pi(double a) { return wrap_2pi(a + kPi) - kPi; }

/// Signed smallest rotation from angle `from` to angle `to` [rad], in [-π, π).
inline double angle_diff(double to, double from) { return wrap_pi(to - from); }

/// Pose of the robot body frame b in the navigation frame n.
///
/// The body origin is the midpoint of the drive-wheel axle; n equals b at the start of a
/// task. Orientation is R_nb = Rz(yaw)·Ry(pitch)·Rx(roll) (docs/conventions.md).
struct Pose {
  double x = 0.0;      ///< position of the body origin in n [m]
  double y = 0.0;      ///< position of the body origin in n [m]
  double z = 0.0;      ///< position of the body origin in n [m]
  double roll = 0.0;   ///< rotation about the body x axis [rad]
  double pitch = 0.0;  ///< rotation about the body y axis, nose down positive [rad]
  double yaw = 0.0;    ///< rotation about the navigation z axis, from +x CCW [rad]
};

/// Rotation R_nb = Rz(yaw)·Ry(pitch)·Rx(roll) of a pose.
inline Eigen::Matrix3d rotation_nb(const Pose& p) {
  return (Eigen::AngleAxisd(p.yaw, Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(p.pitch, Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(p.roll, Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

/// Homogeneous transform T_nb of a pose.
inline Eigen::Isometry3d transform_nb(const Pose& p) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = rotation_nb(p);
  t.translation() << p.x, p.y, p.z;
  return t;
}

}  // namespace ptinav
