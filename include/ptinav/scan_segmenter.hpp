#pragma once
/// @file scan_segmenter.hpp
/// Stage 2 — EKF segmentation of one laser scan into straight-line segments and isolated
/// points (paper §4.1, Eqs. 1–10). docs/scan-preprocessing.md records every
/// decision taken here.
///
/// Three consecutive returns l_i, l_{i+1}, l_{i+2} on one straight line, δ apart in
/// bearing, satisfy l_{i+2} = l_i·l_{i+1} / (2·l_i·cos δ − l_{i+1}) (Eq. 1). An EKF with
/// the state x = (x1, x2) = (l_{i+1}, l_i) predicts each next range from the two before it
/// and a χ² gate on the innovation decides whether the return continues the line.

#include <cmath>
#include <cstdint>

#include <Eigen/Core>

#include "ptinav/frames.hpp"

namespace ptinav {

/// A per-return flag of a scan (valid return, kept return): one bool per beam.
using ScanMask = Eigen::Matrix<bool, Eigen::Dynamic, 1>;

/// Label of a return that lies in no line segment: its process had fewer than
/// `SegmenterParams::min_segment_points` returns.
inline constexpr int32_t kIsolated = -1;
/// Label of a return that is not a distance: flagged invalid by the device, or a range
/// that is not finite or not positive (docs/scan-preprocessing.md, "Labels").
inline constexpr int32_t kInvalid = -2;

/// Parameters of the EKF line segmentation (docs/scan-preprocessing.md, "Defaults").
struct SegmenterParams {
  double angular_step_rad = deg2rad(1.0);  ///< δ: bearing step of the returns, in (0, π/2) [rad]
  double range_sigma_m = 0.010;            ///< σ_r: range noise; R = σ_r², P(2|2) = σ_r²·I [m]
  double process_sigma_m = 0.005;          ///< σ_q: process noise, Q = diag(σ_q², σ_q²) [m]
  double gate = 3.84;                      ///< ε: gate on ζ = y²/S, χ²(1) at 95 % [-]
  int min_segment_points = 3;              ///< shortest process that is a line segment (≥ 3) [-]
};

/// Throws std::invalid_argument naming the field if a parameter is out of its domain
/// (δ outside (0, π/2), σ_r ≤ 0, σ_q < 0, ε ≤ 0, non-finite values, or fewer than 3
/// points per segment: two points always lie on a line, so they are no evidence of one).
void validate(const SegmenterParams& params);

/// The EKF of one process (Eqs. 2–10), exposed for tests and for readers of the paper.
///
/// State x = (x1, x2) = (l_{i+1}, l_i) [m]; P is its 2×2 covariance [m²] (kept symmetric,
/// stored as p11, p12, p22). All operations are a few scalar flops; nothing allocates.
class RangeLineEkf {
 public:
  /// Starts a process from its first two returns z(1), z(2) [m]:
  /// x̂(2|2) = (z(2), z(1)), P(2|2) = diag(σ_r², σ_r²) (paper §4.1).
  void initialise(double z1_m, double z2_m, double range_sigma_m) {
    x1_ = z2_m;
    x2_ = z1_m;
    const double r = range_sigma_m * range_sigma_m;
    p11_ = r;
    p12_ = 0.0;
    p22_ = r;
  }

  /// Predict step (Eqs. 2–5, 7): x̂(k+1|k) = F(x̂(k|k)), P(k+1|k) = A·P·Aᵀ + Q.
  ///
  /// @param cos_delta    cos δ of the bearing step [-]
  /// @param process_var  σ_q², the diagonal of Q [m²]
  /// @return false, leaving the filter unchanged, if D = 2·x2·cos δ − x1 ≤ 0 (or the
  ///         prediction is not finite): the line through the two last returns does not
  ///         meet the next beam, so no return can continue it.
  bool predict(double cos_delta, double process_var) {
    const double d = 2.0 * x2_ * cos_delta - x1_;  // D of Eqs. 2 and 5
    if (!(d > 0.0)) return false;
    const double inv_d2 = 1.0 / (d * d);
    const double f1 = x2_ * x1_ / d;                          // Eq. 2, the predicted l_{i+2}
    const double a11 = 2.0 * x2_ * x2_ * cos_delta * inv_d2;  // Jacobian A, Eq. 5
    const double a12 = -x1_ * x1_ * inv_d2;
    // A·P·Aᵀ with A = [[a11, a12], [1, 0]], plus Q = diag(σ_q², σ_q²) (Eq. 7).
    const double q11 = a11 * a11 * p11_ + 2.0 * a11 * a12 * p12_ + a12 * a12 * p22_ + process_var;
    const double q12 = a11 * p11_ + a12 * p12_;
    const double q22 = p11_ + process_var;
    if (!std::isfinite(f1) || !std::isfinite(q11) || !std::isfinite(q12)) return false;
    x2_ = x1_;
    x1_ = f1;
    p11_ = q11;
    p12_ = q12;
    p22_ = q22;
    return true;
  }

  /// Innovation y = z(k+1) − B·x̂(k+1|k) of a range z [m], with B = [1 0] (Eqs. 6, 8).
  double innovation(double z_m) const { return z_m - x1_; }

  /// Innovation variance S = B·P(k+1|k)·Bᵀ + σ_r² [m²] (Eq. 8).
  double innovation_variance(double range_var) const { return p11_ + range_var; }

  /// Update step (Eqs. 9–10) with innovation y [m] and its variance S [m²]:
  /// K = P·Bᵀ/S, x̂ += K·y, P −= K·B·P.
  void update(double y_m, double s_m2) {
    const double k1 = p11_ / s_m2;
    const double k2 = p12_ / s_m2;
    x1_ += k1 * y_m;
    x2_ += k2 * y_m;
    // (I − K·B)·P, written for the symmetric P: p22 − k2·p12 keeps it symmetric.
    const double n11 = p11_ - k1 * p11_;
    const double n12 = p12_ - k1 * p12_;
    const double n22 = p22_ - k2 * p12_;
    p11_ = n11;
    p12_ = n12;
    p22_ = n22;
  }

  double x1() const { return x1_; }    ///< estimate of l_{i+1}, the newest range [m]
  double x2() const { return x2_; }    ///< estimate of l_i, the range before it [m]
  double p11() const { return p11_; }  ///< P(1,1) [m²]
  double p12() const { return p12_; }  ///< P(1,2) = P(2,1) [m²]
  double p22() const { return p22_; }  ///< P(2,2) [m²]

 private:
  double x1_ = 0.0, x2_ = 0.0;
  double p11_ = 0.0, p12_ = 0.0, p22_ = 0.0;
};

/// Segments one scan into line segments and isolated points (Eqs. 1–10).
///
/// Returns are taken in scan order (increasing bearing). A return is invalid when
/// `valid[i]` is false or its range is not finite or not > 0; it is labelled kInvalid,
/// ends the current process and belongs to none. A process starts at a valid return; its
/// second return initialises the EKF without a gate (x̂(2|2) = (z(2), z(1)),
/// P(2|2) = σ_r²·I); every further return is predicted and gated: it joins the process if
/// ζ = y²/S ≤ ε, and then updates the filter. Otherwise the process ends at the previous
/// return and a new process starts at this one (so the return that broke the line is the
/// first return of the next process). A failed prediction (D ≤ 0, see
/// RangeLineEkf::predict) is a break too. A process of at least `min_segment_points`
/// returns becomes a segment; the returns of a shorter one are isolated.
///
/// @param ranges_m  n ranges [m], in scan order
/// @param valid     n device flags: true where the return is a distance
/// @param params    EKF parameters (throws std::invalid_argument if out of domain)
/// @param labels    out, n entries: the segment index 0, 1, … (increasing in scan order,
///                  each segment a contiguous run of returns), kIsolated or kInvalid
/// @return the number of segments
/// Throws std::invalid_argument if the lengths differ. Runs in O(n) without allocating.
int segment_scan(const Eigen::Ref<const Eigen::VectorXd>& ranges_m, const Eigen::Ref<const ScanMask>& valid,
                 const SegmenterParams& params, Eigen::Ref<Eigen::VectorXi> labels);

}  // namespace ptinav
