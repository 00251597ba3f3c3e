#include "ptinav/sensor_model.hpp"

#include <cmath>
#include <stdexcept>

namespace ptinav {

Eigen::Isometry3d transform_br(const MountParams& mount) {
  Eigen::Isometry3d t_bs = Eigen::Isometry3d::Identity();
  t_bs.translation() << mount.bracket_x_m, 0.0, mount.bracket_z_m;
  // Positive rotation about y tips x toward −z: nose down in REP-103 (docs/conventions.md).
  Eigen::Isometry3d t_sl(Eigen::AngleAxisd(mount.tilt_rad, Eigen::Vector3d::UnitY()));
  Eigen::Isometry3d t_lr = Eigen::Isometry3d::Identity();
  t_lr.translation() << mount.receiver_x_m, 0.0, mount.receiver_z_m;
  return t_bs * t_sl * t_lr;
}

Eigen::Vector3d beam_point(const Pose& pose, const MountParams& mount, double range_m, double bearing_rad) {
  const Eigen::Vector3d p_r(range_m * std::cos(bearing_rad), range_m * std::sin(bearing_rad), 0.0);
  return transform_nb(pose) * (transform_br(mount) * p_r);
}

void scan_to_points(const Pose& pose, const MountParams& mount,
                    const Eigen::Ref<const Eigen::VectorXd>& ranges_m,
                    const Eigen::Ref<const Eigen::VectorXd>& bearings_rad,
                    Eigen::Ref<Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>> points_n) {
  if (ranges_m.size() != bearings_rad.size() || points_n.rows() != ranges_m.size()) {
    throw std::invalid_argument("scan_to_points: ranges, bearings and points differ in length");
  }
  // [q_ij] of Eq. 11, computed once per scan.
  const Eigen::Isometry3d q = transform_nb(pose) * transform_br(mount);
  const Eigen::Matrix3d& r = q.linear();
  const Eigen::Vector3d& t = q.translation();
  for (Eigen::Index i = 0; i < ranges_m.size(); ++i) {
    const double lc = ranges_m[i] * std::cos(bearings_rad[i]);
    const double ls = ranges_m[i] * std::sin(bearings_rad[i]);
    points_n.row(i) = (r.col(0) * lc + r.col(1) * ls + t).transpose();
  }
}

HeightPartials height_partials(const Pose& pose, const MountParams& mount, double range_m,
                               double bearing_rad) {
  const Eigen::Isometry3d t_br = transform_br(mount);
  const Eigen::Vector3d dir_r(std::cos(bearing_rad), std::sin(bearing_rad), 0.0);
  const Eigen::Vector3d p = t_br * (range_m * dir_r);  // return in the body frame
  const Eigen::Vector3d dp_dl = t_br.linear() * dir_r;

  const double sr = std::sin(pose.roll), cr = std::cos(pose.roll);
  const double sp = std::sin(pose.pitch), cp = std::cos(pose.pitch);
  // Third row of Ry(θ)Rx(φ): (−sθ, cθ sφ, cθ cφ).
  const Eigen::Vector3d row_z(-sp, cp * sr, cp * cr);

  HeightPartials d;
  d.dz_drange = row_z.dot(dp_dl);
  d.dz_droll = cp * cr * p.y() - cp * sr * p.z();
  d.dz_dpitch = -cp * p.x() - sp * sr * p.y() - sp * cr * p.z();
  d.dz_dyaw = 0.0;
  return d;
}

}  // namespace ptinav
