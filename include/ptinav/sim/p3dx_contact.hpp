#pragma once
/// @file p3dx_contact.hpp
/// The simulated P3-DX's terrain contact (docs/simulator.md, "P3-DX model"): where the
/// two drive wheels and the rear caster rest on the height field, the body's z, roll and
/// pitch that follow, the grade along the heading, and whether a wheel meets a step it
/// cannot climb or the body's underside touches the terrain. It is the inner loop of
/// python/ptinav/sim/robot.py (P3dxModel._settle, _check_body, _settle_converged), which
/// builds the geometry and keeps the sensor models.
///
/// Arithmetic: every operation is the one the former NumPy code performed, in the same
/// order, so that the results are the same to the last bit. Matrix products and dot
/// products are accumulated left to right with fused multiply-adds,
/// s = a₀b₀, s = fma(a_k, b_k, s), which is what the FMA kernels of OpenBLAS (the BLAS
/// NumPy links) compute for these small shapes; element-wise NumPy operations are plain
/// IEEE operations. The explicit std::fma calls are the only fused operations meant: the
/// default build targets baseline x86-64, where the compiler cannot fuse a multiply and
/// an add of its own; a build for an FMA target (-march=native and the like) must compile
/// cpp/sim/p3dx_contact.cpp with -ffp-contract=off (tests/python/test_sim_robot.py
/// would catch the difference).
///
/// This code belongs to the simulator: the navigation core never includes it.

#include <array>
#include <vector>

#include <Eigen/Core>

#include "ptinav/sim/raycast.hpp"

namespace ptinav::sim {

/// Fixed geometry of the wheels, the caster and the body underside (body frame).
struct P3dxGeometry {
  /// Wheel and caster centres, rows left wheel, right wheel, caster; row-major 3 × 3 [m].
  std::array<double, 9> centres_b{};
  /// Lower-rim samples of all three discs, concatenated (left, right: n_wheel each;
  /// caster: n_caster): rim = centre + d·x_b − s·z_b [m]; drop = how far the rim point
  /// lies above the disc's lowest point [m].
  std::vector<double> rim_d, rim_s, drop;
  int n_wheel = 0;   ///< rim samples per drive wheel
  int n_caster = 0;  ///< rim samples of the caster
  /// Where the grade is sampled along the heading [m], and the least-squares slope
  /// weights of those samples.
  std::vector<double> grade_x, grade_xc;
  /// Body underside sample points in the body frame (x, y, z rows) [m].
  std::vector<double> body_x, body_y, body_z;
  double max_step_m = 0.025;    ///< highest step a wheel climbs [m]
  double track_width_m = 0.33;  ///< distance between the drive wheels [m]
  double caster_x_m = -0.20;    ///< caster contact ahead of the axle [m]
  double caster_dz_m = 0.0;     ///< caster centre height above the axle, r_c − r_w [m]

  /// Throws std::invalid_argument if the arrays do not fit together.
  void validate() const;
};

/// What is wrong with a settled pose.
enum class ContactProblem : int {
  kNone = 0,
  kWheelOffTerrain = 1,  ///< a rim or grade sample lies outside the field
  kStep = 2,             ///< a wheel meets a step higher than max_step_m (see `wheel`, `step_up`)
  kBodyOffTerrain = 3,   ///< a body sample lies outside the field
  kBodyTouches = 4,      ///< the underside touches the terrain (see `touch_x`, `touch_y`)
};

/// A settled pose of the robot standing at (x, y, yaw).
struct ContactState {
  ContactProblem problem = ContactProblem::kNone;
  int wheel = -1;                           ///< kStep: 0 left wheel, 1 right wheel, 2 caster
  bool step_up = false;                     ///< kStep: a step up (support ahead of the motion), else a drop
  double touch_x = 0.0, touch_y = 0.0;      ///< kBodyTouches: the deepest touching sample [m]
  double z = 0.0, roll = 0.0, pitch = 0.0;  ///< body origin height [m], attitude [rad]
  double grade = 0.0;                       ///< grade along the heading [rad]
};

/// R = Rz(yaw)·Ry(pitch)·Rx(roll), row-major, with the operations of
/// ptinav.sim.robot.rotation_from_euler.
std::array<double, 9> rotation_zyx(double roll, double pitch, double yaw);

/// One settling pass (robot.py P3dxModel._settle): the discs are placed with the
/// attitude guess; each centre rests where its lower rim first touches the terrain; roll
/// and pitch follow from the three centres (4 Newton steps). With `check_body` the
/// underside is then checked at the attitude found.
ContactState settle(const HeightField& field, const P3dxGeometry& g, double x, double y, double yaw,
                    double v_left, double v_right, double roll_guess, double pitch_guess, bool check_body);

/// The body underside of a settled state against the terrain (robot.py _check_body);
/// sets the state's problem if it touches or leaves the field.
void check_body(const HeightField& field, const P3dxGeometry& g, ContactState& state, double x, double y,
                double yaw);

/// settle() repeated until the attitude used to place the rims agrees with the one found
/// within `tol` [rad] (at most `iterations` passes), then the body checked once
/// (robot.py _settle_converged).
ContactState settle_converged(const HeightField& field, const P3dxGeometry& g, double x, double y, double yaw,
                              double v_left, double v_right, double roll, double pitch, int iterations,
                              double tol);

/// Mean body angular rate over a substep of length h [s] that turns the body from
/// attitude (roll0, pitch0, yaw0) to (roll1, pitch1, yaw1): log(R_old^T R_new) / h
/// (robot.py _rotation_log) [rad/s].
Eigen::Vector3d body_rates(double roll0, double pitch0, double yaw0, double roll1, double pitch1, double yaw1,
                           double h);

}  // namespace ptinav::sim
