// Navigation cycle (paper §7.2): scans of an analytic world, odometry of a known motion.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <stdexcept>

#include "ptinav/navigation_cycle.hpp"

using namespace ptinav;

namespace {

constexpr double kAxleHeight = 0.0975;  // P3-DX: 195 mm wheels, body origin at the axle
constexpr double kScanPeriod = 1.0 / 75.0;

/// Flat ground at z = −kAxleHeight in n, with an optional step (curb) of `step_height`
/// for x ≥ step_x. Returns the range of the beam at `bearing` from `pose`, or 0 (no echo).
double cast(const Pose& pose, const MountParams& mount, double bearing, double step_x, double step_height) {
  const Eigen::Isometry3d t = transform_nb(pose) * transform_br(mount);
  const Eigen::Vector3d o = t.translation();
  const Eigen::Vector3d u = t.linear() * Eigen::Vector3d(std::cos(bearing), std::sin(bearing), 0.0);
  const double zg = -kAxleHeight, zt = -kAxleHeight + step_height;
  if (u.z() >= 0.0) return 0.0;
  const double t_ground = (zg - o.z()) / u.z();
  if (step_height <= 0.0 || o.x() + t_ground * u.x() < step_x) return t_ground;
  if (u.x() > 0.0) {
    const double t_face = (step_x - o.x()) / u.x();
    if (t_face > 0.0 && o.z() + t_face * u.z() <= zt) return t_face;
  }
  return (zt - o.z()) / u.z();
}

struct Drive {
  NavigationParams params;
  NavigationCycle cycle{params};
  double speed_mps = 0.3;
  double step_x = 0.0, step_height = 0.0;
  double t = 0.0;
  CycleResult last;

  Drive() { cycle.reset(Pose{}, 0.0, 8.0, 0.0); }

  // Drives straight along +x at speed_mps for `cycles` cycles (the true motion, not the
  // command: the test controls the robot), feeding odometry at 100 Hz and scans at 75 Hz.
  void run(int cycles) {
    const int beams = params.scan.beams, k = params.scans_per_cycle;
    for (int c = 0; c < cycles; ++c) {
      Eigen::VectorXd times(k);
      ScanBlockD ranges(k, beams), refl(k, beams);
      ScanBlockMask valid(k, beams);
      for (int s = 0; s < k; ++s) {
        t += kScanPeriod;
        // Odometry up to the scan time, 10 ms steps.
        while (odo_t_ + 0.01 <= t + 1e-12) {
          odo_t_ += 0.01;
          cycle.add_gyro(odo_t_, Eigen::Vector3d::Zero());
          cycle.add_encoders(odo_t_, speed_mps * 0.01, speed_mps * 0.01);
        }
        times[s] = t;
        const Pose pose{speed_mps * t, 0.0, 0.0, 0.0, 0.0, 0.0};
        for (int b = 0; b < beams; ++b) {
          const double bearing = params.scan.first_bearing_rad + b * params.scan.angular_step_rad;
          const double r = cast(pose, params.mount, bearing, step_x, step_height);
          ranges(s, b) = r;
          valid(s, b) = r > 0.0 && r < 8.183;
          refl(s, b) = 120.0;
        }
      }
      // The pose estimator must cover the last scan: one more odometry step past it.
      odo_t_ += 0.01;
      cycle.add_gyro(odo_t_, Eigen::Vector3d::Zero());
      cycle.add_encoders(odo_t_, speed_mps * 0.01, speed_mps * 0.01);
      last = cycle.run(times, ranges, refl, valid);
    }
  }

 private:
  double odo_t_ = 0.0;
};

}  // namespace

TEST(NavigationCycle, FlatGroundIsRegisteredAtTheGroundHeightAndLeavesTheWayFree) {
  Drive drive;
  drive.run(30);  // 2.8 s, 0.84 m
  const CycleDiagnostics& d = drive.last.diagnostics;
  EXPECT_EQ(d.scans, 7);
  EXPECT_EQ(d.returns_used, 7 * 151);
  EXPECT_EQ(d.mixed_pixels_removed, 0);
  EXPECT_EQ(d.pose_clamped, 0);
  EXPECT_NEAR(d.pose.x, 0.3 * 30 * 7 * kScanPeriod, 1e-6);
  // Every registered cell holds the ground's height.
  const SeenCells cells = drive.cycle.map().seen_cells();
  ASSERT_GT(cells.i.size(), 100u);
  for (double h : cells.elevation_m) EXPECT_NEAR(h, -kAxleHeight, 1e-6);
  // Flat ground: no sector is blocked, the heading is the goal's direction (+x).
  const SteeringCommand& c = drive.last.command;
  EXPECT_FALSE(c.blocked);
  EXPECT_NEAR(angle_diff(c.heading_rad, 0.0), 0.0, deg2rad(5.0));
  EXPECT_GT(c.v_mps, 0.0);
  EXPECT_LE(c.v_mps, drive.params.steering.max_speed_mps);
  EXPECT_LE(std::abs(c.omega_radps), drive.params.steering.max_turn_rate_radps);
  EXPECT_NEAR(d.histogram.maxCoeff(), 0.0, 1e-9);
}

TEST(NavigationCycle, ACurbAheadRaisesAHillInTheForwardSectors) {
  Drive drive;
  drive.step_x = 3.0;
  drive.step_height = 0.12;
  // The beams climb onto the curb's top once their ground hit would lie 0.12 / tan 10°
  // = 0.68 m beyond its face: after about 0.95 m of travel. Drive 1.4 m.
  drive.run(50);
  const CycleDiagnostics& d = drive.last.diagnostics;
  // Cells beyond the curb hold its top; cells before it the ground.
  const SeenCells cells = drive.cycle.map().seen_cells();
  const double cs = drive.params.map.cell_size_m;
  int top = 0;
  for (std::size_t n = 0; n < cells.i.size(); ++n) {
    const double x0 = cells.i[n] * cs, x1 = x0 + cs;
    if (x0 >= 3.0) {
      EXPECT_NEAR(cells.elevation_m[n], -kAxleHeight + 0.12, 1e-6);
      ++top;
    } else if (x1 <= 3.0) {
      EXPECT_NEAR(cells.elevation_m[n], -kAxleHeight, 1e-6);
    }
  }
  EXPECT_GT(top, 20);
  // The sectors facing the curb (around 0°) carry PTI; those facing back (180°) none.
  const int n = drive.params.histogram.sectors;
  const double ahead = d.histogram[0] + d.histogram[n - 1];
  EXPECT_GT(ahead, 0.0);
  EXPECT_NEAR(d.histogram[n / 2], 0.0, 1e-9);
}

TEST(NavigationCycle, MismatchedScanBlocksAreRejected) {
  NavigationCycle cycle;
  cycle.reset(Pose{}, 0.0, 1.0, 0.0);
  Eigen::VectorXd times(2);
  times << 0.1, 0.2;
  ScanBlockD ranges(2, 180), refl(2, 181);
  ScanBlockMask valid(2, 181);
  EXPECT_THROW(cycle.run(times, ranges, refl, valid), std::invalid_argument);
}

TEST(NavigationCycle, RunBeforeResetIsALogicError) {
  NavigationCycle cycle;
  Eigen::VectorXd times(1);
  times << 0.1;
  ScanBlockD ranges = ScanBlockD::Ones(1, 181), refl = ScanBlockD::Zero(1, 181);
  ScanBlockMask valid = ScanBlockMask::Constant(1, 181, true);
  EXPECT_THROW(cycle.run(times, ranges, refl, valid), std::logic_error);
}

TEST(NavigationCycle, ImpossibleParametersNameTheField) {
  NavigationParams p;
  p.scans_per_cycle = 0;
  try {
    NavigationCycle cycle(p);
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("scans_per_cycle"), std::string::npos);
  }
}

TEST(NavigationCycle, TheScanPeriodIsTheLms200sAndMustBePositive) {
  EXPECT_EQ(ScanLayout{}.scan_period_s, kScanPeriod);  // 1/75 s: the mirror at 75 Hz (TL p. 19)
  for (double bad : {0.0, -kScanPeriod, std::numeric_limits<double>::quiet_NaN(),
                     std::numeric_limits<double>::infinity()}) {
    NavigationParams p;
    p.scan.scan_period_s = bad;
    try {
      NavigationCycle cycle(p);
      ADD_FAILURE() << "expected std::invalid_argument for " << bad;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("scan.scan_period_s"), std::string::npos);
    }
  }
}
