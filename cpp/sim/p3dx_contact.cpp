#include "ptinav/sim/p3dx_contact.hpp"

#include <cmath>
#include <stdexcept>

namespace ptinav::sim {

namespace {

// Row-major 3 × 3 access.
inline double at(const std::array<double, 9>& m, int i, int j) { return m[3 * i + j]; }

// a₀b₀ + a₁b₁ + a₂b₂ accumulated left to right with fused multiply-adds (see the header).
inline double dot3(double a0, double b0, double a1, double b1, double a2, double b2) {
  double s = a0 * b0;
  s = std::fma(a1, b1, s);
  return std::fma(a2, b2, s);
}

// Python's max(lo, min(hi, v)) for floats (NaN → hi, as Python's min/max return it).
inline double py_clamp(double v, double lo, double hi) {
  const double m = v < hi ? v : hi;
  return m > lo ? m : lo;
}

}  // namespace

void P3dxGeometry::validate() const {
  const size_t n_rim = 2 * static_cast<size_t>(n_wheel) + static_cast<size_t>(n_caster);
  if (n_wheel < 1 || n_caster < 1) throw std::invalid_argument("P3dxGeometry: empty rims");
  if (rim_d.size() != n_rim || rim_s.size() != n_rim || drop.size() != n_rim) {
    throw std::invalid_argument("P3dxGeometry: rim_d, rim_s, drop must hold 2·n_wheel + n_caster values");
  }
  if (grade_x.empty() || grade_xc.size() != grade_x.size()) {
    throw std::invalid_argument("P3dxGeometry: grade_x and grade_xc must be non-empty and of equal length");
  }
  if (body_x.empty() || body_y.size() != body_x.size() || body_z.size() != body_x.size()) {
    throw std::invalid_argument("P3dxGeometry: body_x, body_y, body_z must be non-empty and of equal length");
  }
}

std::array<double, 9> rotation_zyx(double roll, double pitch, double yaw) {
  const double cr = std::cos(roll), sr = std::sin(roll);
  const double cp = std::cos(pitch), sp = std::sin(pitch);
  const double cy = std::cos(yaw), sy = std::sin(yaw);
  return {cy * cp,
          cy * sp * sr - sy * cr,
          cy * sp * cr + sy * sr,
          sy * cp,
          sy * sp * sr + cy * cr,
          sy * sp * cr - cy * sr,
          -sp,
          cp * sr,
          cp * cr};
}

void check_body(const HeightField& field, const P3dxGeometry& g, ContactState& state, double x, double y,
                double yaw) {
  if (state.problem != ContactProblem::kNone) return;
  const std::array<double, 9> rot = rotation_zyx(state.roll, state.pitch, yaw);
  const size_t n = g.body_x.size();
  bool touches = false;
  double worst = 0.0;
  for (size_t k = 0; k < n; ++k) {
    // body = R · p (a matrix product, see the header), then shifted to (x, y, z).
    const double wx =
        dot3(at(rot, 0, 0), g.body_x[k], at(rot, 0, 1), g.body_y[k], at(rot, 0, 2), g.body_z[k]) + x;
    const double wy =
        dot3(at(rot, 1, 0), g.body_x[k], at(rot, 1, 1), g.body_y[k], at(rot, 1, 2), g.body_z[k]) + y;
    const double wz =
        dot3(at(rot, 2, 0), g.body_x[k], at(rot, 2, 1), g.body_y[k], at(rot, 2, 2), g.body_z[k]) + state.z;
    const double hb = field.height(wx, wy);
    if (std::isnan(hb)) {
      state.problem = ContactProblem::kBodyOffTerrain;
      return;
    }
    if (hb > wz) touches = true;
    const double depth = hb - wz;
    if (k == 0 || depth > worst) {  // the first largest, as numpy.argmax
      worst = depth;
      state.touch_x = wx;
      state.touch_y = wy;
    }
  }
  if (touches) {
    state.problem = ContactProblem::kBodyTouches;
  } else {
    state.touch_x = state.touch_y = 0.0;
  }
}

ContactState settle(const HeightField& field, const P3dxGeometry& g, double x, double y, double yaw,
                    double v_left, double v_right, double roll_guess, double pitch_guess, bool check) {
  ContactState state;
  const std::array<double, 9> rot = rotation_zyx(roll_guess, pitch_guess, yaw);
  // Disc centres relative to (x, y, z): centres_b · Rᵀ.
  double centres[3][3];
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      centres[i][j] = dot3(at(g.centres_b, i, 0), at(rot, j, 0), at(g.centres_b, i, 1), at(rot, j, 1),
                           at(g.centres_b, i, 2), at(rot, j, 2));
    }
  }
  const double bx0 = at(rot, 0, 0), bx1 = at(rot, 1, 0), bx2 = at(rot, 2, 0);
  const double bz0 = at(rot, 0, 2), bz1 = at(rot, 1, 2), bz2 = at(rot, 2, 2);
  const int n_rim = 2 * g.n_wheel + g.n_caster;
  const int starts[4] = {0, g.n_wheel, 2 * g.n_wheel, n_rim};
  // Each disc rests where its lower rim first touches: its centre at max(h(rim) − offset).
  double centre_z[3];
  int best_k[3];
  for (int j = 0; j < 3; ++j) {
    double best = 0.0;
    int kbest = starts[j];
    for (int k = starts[j]; k < starts[j + 1]; ++k) {
      const double d = g.rim_d[k], s = g.rim_s[k];
      const double px = ((x + centres[j][0]) + d * bx0) - s * bz0;
      const double py = ((y + centres[j][1]) + d * bx1) - s * bz1;
      const double h = field.height(px, py);
      if (std::isnan(h)) {
        state.problem = ContactProblem::kWheelOffTerrain;
        return state;
      }
      const double lift = h - (d * bx2 - s * bz2);
      if (k == starts[j] || lift > best) {  // the first largest, as numpy.argmax
        best = lift;
        kbest = k;
      }
    }
    centre_z[j] = best;
    best_k[j] = kbest;
  }
  // Grade along the heading: least-squares slope of the terrain under the body's length
  // (a dot product, see the header).
  const double c = std::cos(yaw), sn = std::sin(yaw);
  double slope = 0.0;
  for (size_t k = 0; k < g.grade_x.size(); ++k) {
    const double h = field.height(x + c * g.grade_x[k], y + sn * g.grade_x[k]);
    if (std::isnan(h)) {
      state.problem = ContactProblem::kWheelOffTerrain;
      return state;
    }
    slope = k == 0 ? g.grade_xc[k] * h : std::fma(g.grade_xc[k], h, slope);
  }
  state.grade = std::atan(slope);
  const double vel[3] = {v_left, v_right, 0.5 * (v_left + v_right)};
  for (int j = 0; j < 3; ++j) {
    const int k = best_k[j];
    if (state.problem == ContactProblem::kNone && g.drop[k] > g.max_step_m && vel[j] != 0.0) {
      state.problem = ContactProblem::kStep;
      state.wheel = j;
      state.step_up = g.rim_d[k] * vel[j] > 0.0;
    }
  }
  const double z_l = centre_z[0], z_r = centre_z[1], z_c = centre_z[2];
  const double z = 0.5 * (z_l + z_r);
  // Roll from the wheel centres (Δz = track·cos θ·sin φ), pitch from the caster's centre
  // at body (x_c, 0, r_c − r_w): z_c − z = −x_c sin θ + (r_c − r_w) cos θ cos φ.
  double roll = 0.0, pitch = 0.0;
  const double a = g.caster_x_m, b0 = g.caster_dz_m;
  for (int it = 0; it < 4; ++it) {
    roll = std::asin(py_clamp((z_l - z_r) / (g.track_width_m * std::cos(pitch)), -1.0, 1.0));
    const double b = b0 * std::cos(roll);
    const double gv = (-a) * std::sin(pitch) + b * std::cos(pitch) - (z_c - z);
    const double dg = (-a) * std::cos(pitch) - b * std::sin(pitch);
    pitch -= gv / dg;
  }
  state.z = z;
  state.roll = roll;
  state.pitch = pitch;
  if (check) check_body(field, g, state, x, y, yaw);
  return state;
}

ContactState settle_converged(const HeightField& field, const P3dxGeometry& g, double x, double y, double yaw,
                              double v_left, double v_right, double roll, double pitch, int iterations,
                              double tol) {
  ContactState state = settle(field, g, x, y, yaw, v_left, v_right, roll, pitch, false);
  for (int i = 0; i < iterations - 1; ++i) {
    if (state.problem != ContactProblem::kNone ||
        (std::abs(state.roll - roll) < tol && std::abs(state.pitch - pitch) < tol)) {
      break;
    }
    roll = state.roll;
    pitch = state.pitch;
    state = settle(field, g, x, y, yaw, v_left, v_right, roll, pitch, false);
  }
  check_body(field, g, state, x, y, yaw);
  return state;
}

Eigen::Vector3d body_rates(double roll0, double pitch0, double yaw0, double roll1, double pitch1, double yaw1,
                           double h) {
  const std::array<double, 9> r0 = rotation_zyx(roll0, pitch0, yaw0);
  const std::array<double, 9> r1 = rotation_zyx(roll1, pitch1, yaw1);
  double m[3][3];  // R_oldᵀ · R_new
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      m[i][j] = dot3(at(r0, 0, i), at(r1, 0, j), at(r0, 1, i), at(r1, 1, j), at(r0, 2, i), at(r1, 2, j));
    }
  }
  // Rotation vector (axis × angle) of m.
  const double trace = (m[0][0] + m[1][1]) + m[2][2];
  const double angle = std::acos(py_clamp(0.5 * (trace - 1.0), -1.0, 1.0));
  Eigen::Vector3d w(m[2][1] - m[1][2], m[0][2] - m[2][0], m[1][0] - m[0][1]);
  if (angle < 1e-9) {
    w = 0.5 * w;
  } else {
    w = w * (angle / (2.0 * std::sin(angle)));
  }
  return w / h;
}

}  // namespace ptinav::sim
