#pragma once
/// @file sensor_model.hpp
/// Stage 1 — the tilted laser rangefinder's geometry (paper Eq. 11, Fig. 5;
/// docs/conventions.md, "Scanner mount and scan layout").
///
/// Chain of frames n ← b (robot pose) ← s (bracket) ← l (LRF, tilted) ← r (receiver):
/// p_n = T_nb · T_bs · T_sl(α) · T_lr · [l cos β, l sin β, 0, 1]ᵀ. The product is the
/// paper's matrix [q_ij].

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "ptinav/frames.hpp"

namespace ptinav {

/// Mounting geometry of the LRF on the robot (docs/conventions.md, REP-103 body frame).
struct MountParams {
  double bracket_x_m = 0.15;      ///< m: bracket origin ahead of the body origin [m]
  double bracket_z_m = 0.30;      ///< g+h: bracket origin above the body origin [m]
  double tilt_rad = deg2rad(10);  ///< α: LRF tilt about y_s, nose down positive [rad]
  double receiver_x_m = 0.0;      ///< b: receiver origin along x_l [m]
  double receiver_z_m = 0.06;     ///< p: receiver origin along z_l [m]
};

/// Fixed transform T_br = T_bs · T_sl(α) · T_lr from the receiver frame r to the body frame.
Eigen::Isometry3d transform_br(const MountParams& mount);

/// Point in the navigation frame hit by a return of range `range_m` at bearing
/// `bearing_rad` (from x_r, counter-clockwise) with the robot at `pose` (Eq. 11).
Eigen::Vector3d beam_point(const Pose& pose, const MountParams& mount, double range_m, double bearing_rad);

/// Transforms a whole scan at one pose (Eq. 11).
///
/// @param pose        robot pose while the scan was taken
/// @param mount       mounting geometry
/// @param ranges_m    n ranges [m]
/// @param bearings_rad n bearings [rad]
/// @param points_n    out: n × 3 points in the navigation frame [m]
void scan_to_points(const Pose& pose, const MountParams& mount,
                    const Eigen::Ref<const Eigen::VectorXd>& ranges_m,
                    const Eigen::Ref<const Eigen::VectorXd>& bearings_rad,
                    Eigen::Ref<Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>> points_n);

/// Partial derivatives of the height z_n of a return (Eq. 11) with respect to the range
/// and the robot's Euler angles, as used by the motion-continuity bound (Eq. 12).
struct HeightPartials {
  double dz_drange = 0.0;  ///< ∂z_n/∂l [m/m]
  double dz_droll = 0.0;   ///< ∂z_n/∂φ [m/rad]
  double dz_dpitch = 0.0;  ///< ∂z_n/∂θ [m/rad]
  double dz_dyaw = 0.0;    ///< ∂z_n/∂ψ [m/rad]; exactly 0, since Rz leaves z unchanged
};

/// Analytic partials of z_n at a pose for one return.
///
/// With R_nb = Rz(ψ)Ry(θ)Rx(φ), z_n = z − sin θ·p_x + cos θ sin φ·p_y + cos θ cos φ·p_z,
/// where p = T_br·[l cos β, l sin β, 0] is the return in the body frame.
HeightPartials height_partials(const Pose& pose, const MountParams& mount, double range_m,
                               double bearing_rad);

}  // namespace ptinav
