// Sensor model (Eq. 11): values derived by hand from the mount geometry.
#include <gtest/gtest.h>

#include <cmath>

#include "ptinav/sensor_model.hpp"

using namespace ptinav;

namespace {
// Height of the receiver above the body origin and the bearing-0 ray direction, by hand:
// receiver at (m, 0, g+h) + Ry(α)(b, 0, p); ray direction Ry(α)(1, 0, 0) = (cos α, 0, −sin α).
double analytic_ground_range(const MountParams& mt, double ground_z) {
  const double sa = std::sin(mt.tilt_rad), ca = std::cos(mt.tilt_rad);
  const double z0 = mt.bracket_z_m - sa * mt.receiver_x_m + ca * mt.receiver_z_m;
  return (z0 - ground_z) / sa;
}
}  // namespace

TEST(SensorModel, CentralBeamHitsFlatGroundAtAnalyticDistance) {
  MountParams mt;
  const double ground_z = -0.0975;  // axle height of a P3-DX wheel (195 mm)
  const double l = analytic_ground_range(mt, ground_z);
  EXPECT_NEAR(l, (0.30 + 0.06 * std::cos(deg2rad(10)) + 0.0975) / std::sin(deg2rad(10)), 1e-12);
  const Eigen::Vector3d p = beam_point(Pose{}, mt, l, 0.0);
  EXPECT_NEAR(p.z(), ground_z, 1e-12);
  EXPECT_NEAR(p.y(), 0.0, 1e-12);
  EXPECT_NEAR(p.x(), 0.15 + 0.06 * std::sin(deg2rad(10)) + l * std::cos(deg2rad(10)), 1e-12);
}

TEST(SensorModel, YawedAndTranslatedPoseMovesThePointRigidly) {
  MountParams mt;
  Pose pose{2.0, -1.0, 0.5, 0.0, 0.0, deg2rad(90)};
  const Eigen::Vector3d p0 = beam_point(Pose{}, mt, 3.0, deg2rad(20));
  const Eigen::Vector3d p1 = beam_point(pose, mt, 3.0, deg2rad(20));
  // Rz(90°) maps (x, y) to (−y, x).
  EXPECT_NEAR(p1.x(), 2.0 - p0.y(), 1e-12);
  EXPECT_NEAR(p1.y(), -1.0 + p0.x(), 1e-12);
  EXPECT_NEAR(p1.z(), 0.5 + p0.z(), 1e-12);
}

TEST(SensorModel, NoseDownPitchBringsTheGroundHitCloser) {
  MountParams mt;
  Pose pitched;
  pitched.pitch = deg2rad(5);  // nose down: the beam now looks down at 15°
  const double sa = std::sin(deg2rad(15));
  // Receiver height with the body pitched: Ry(5°)·(m, 0, g+h) + Ry(15°)(b, 0, p).
  const double z0 = -std::sin(deg2rad(5)) * 0.15 + std::cos(deg2rad(5)) * 0.30 + std::cos(deg2rad(15)) * 0.06;
  const double l = z0 / sa;
  EXPECT_NEAR(beam_point(pitched, mt, l, 0.0).z(), 0.0, 1e-12);
}

TEST(SensorModel, ScanToPointsMatchesBeamPoint) {
  MountParams mt;
  Pose pose{1.0, 2.0, 0.1, 0.05, -0.03, 1.2};
  Eigen::VectorXd ranges(3), bearings(3);
  ranges << 1.0, 2.0, 3.0;
  bearings << -1.0, 0.0, 0.7;
  Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> pts(3, 3);
  scan_to_points(pose, mt, ranges, bearings, pts);
  for (int i = 0; i < 3; ++i) {
    const Eigen::Vector3d p = beam_point(pose, mt, ranges[i], bearings[i]);
    EXPECT_NEAR((pts.row(i).transpose() - p).norm(), 0.0, 1e-12);
  }
}

TEST(SensorModel, HeightPartialsMatchCentralDifferences) {
  MountParams mt;
  const Pose pose{0.3, -0.2, 0.05, deg2rad(4), deg2rad(-7), deg2rad(33)};
  const double l = 2.4, beta = deg2rad(-35), h = 1e-6;
  const HeightPartials d = height_partials(pose, mt, l, beta);
  auto z = [&](Pose p, double range) { return beam_point(p, mt, range, beta).z(); };
  Pose a = pose, b = pose;
  a.roll += h;
  b.roll -= h;
  EXPECT_NEAR(d.dz_droll, (z(a, l) - z(b, l)) / (2 * h), 1e-7);
  a = pose;
  b = pose;
  a.pitch += h;
  b.pitch -= h;
  EXPECT_NEAR(d.dz_dpitch, (z(a, l) - z(b, l)) / (2 * h), 1e-7);
  a = pose;
  b = pose;
  a.yaw += h;
  b.yaw -= h;
  EXPECT_NEAR(d.dz_dyaw, (z(a, l) - z(b, l)) / (2 * h), 1e-9);
  EXPECT_NEAR(d.dz_drange, (z(pose, l + h) - z(pose, l - h)) / (2 * h), 1e-7);
}
