#pragma once
/// @file traversability.hpp
/// Stage 5 — terrain traversability analysis (paper §5, Eqs. 15–16; docs/traversability.md).
///
/// For the robot geometric centre (RGC) at a cell, a total-least-squares plane is fitted
/// to the centres (x, y, h) of the seen cells of the (2L+1)×(2L+1) patch around it. A
/// robot standing on that plane with yaw ψ has roll φ = asin(−n·l) and pitch
/// θ = atan2(n·f, n_z), f = (cos ψ, sin ψ, 0), l = (−sin ψ, cos ψ, 0) (the exact
/// form of Eq. 15, docs/traversability.md). The traversability index (Eq. 16) is
///   τ = F1·max(|φ|, |θ|) + F2·σ/N,   φ, θ in degrees, σ = s3² in mm², N seen cells.
/// The "conventional" index replaces max(|φ|, |θ|) by the yaw-free slope acos(n_z).
///
/// Grids are row-major: elevation(r, c) is the cell whose centre is at
/// x = c·cell_size, y = r·cell_size (rows go with +y, columns with +x, docs/conventions.md).

#include <cstdint>
#include <vector>

#include <Eigen/Core>

namespace ptinav {

/// Row-major grid of doubles (elevation [m], traversability index, ...).
using GridD = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
/// Row-major grid of bytes: nonzero where a cell has been seen.
using GridU8 = Eigen::Matrix<std::uint8_t, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
/// N × 3 points, one (x, y, z) per row [m].
using Points3 = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;

/// Parameters of the traversability index (docs/traversability.md).
struct TraversabilityParams {
  int patch_half_size =
      4;             ///< L: the patch is (2L+1)×(2L+1) cells; 4 envelopes a P3-DX at 80 mm cells [cells]
  double f1 = 3.7;   ///< F1: weight of the slope term [TI per degree]
  double f2 = 0.15;  ///< F2: weight of the roughness term σ/N [TI per mm²]
  double min_seen_fraction =
      0.6;                    ///< a patch needs N ≥ ceil(fraction·(2L+1)²) seen cells, else its TI is unknown
  bool conventional = false;  ///< true: slope acos(n_z) (yaw-free) instead of max(|φ|, |θ|)
};

/// Checks a parameter set; throws std::invalid_argument naming the bad field.
void validate(const TraversabilityParams& params);

/// N_min: the fewest seen cells a patch needs for a known TI, ceil(fraction·(2L+1)²),
/// never fewer than 3 (a plane needs three points).
int min_seen_cells(const TraversabilityParams& params);

/// A total-least-squares plane.
struct PlaneFit {
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();  ///< unit normal, n_z ≥ 0
  double residual_m2 = 0.0;  ///< s3²: sum of squared orthogonal distances to the plane [m²]
  int count = 0;             ///< number of points fitted
};

/// Smallest eigenvalue and its unit eigenvector of a symmetric positive semi-definite
/// 3×3 matrix (the scatter matrix of a plane fit).
struct SmallestEigenpair {
  Eigen::Vector3d vector = Eigen::Vector3d::UnitZ();  ///< unit eigenvector, sign not fixed
  double value = 0.0;                                 ///< eigenvalue, clamped to ≥ 0
};

/// Smallest eigenpair of a symmetric PSD 3×3 matrix.
///
/// Newton's method on the characteristic polynomial from λ = 0 (monotone convergence to
/// the smallest root), the eigenvector from the 2×2 block, a residual check, and an
/// iterative QR eigensolver as the fallback whenever the check fails. The result is
/// backward stable: ‖M·v − λ·v‖ ≲ 100·ε·‖M‖.
/// @param scatter symmetric PSD matrix (only its upper triangle is read)
/// @return the smallest eigenvalue and a unit eigenvector
SmallestEigenpair smallest_eigenpair(const Eigen::Matrix3d& scatter);

/// Total-least-squares plane through N ≥ 3 points (paper §5): the normal is the right
/// singular vector of the centred N×3 matrix with the smallest singular value s3 (a
/// Jacobi SVD); the residual is s3².
/// @param points N × 3 points [m]
/// @return unit normal with n_z ≥ 0 (if n_z = 0: n_y ≥ 0, then n_x ≥ 0), residual [m²], N
/// @throws std::invalid_argument if N < 3 or a coordinate is not finite
PlaneFit fit_plane(const Eigen::Ref<const Points3>& points);

/// Roll and pitch of a robot standing on a plane (exact form of Eq. 15, docs/traversability.md).
struct RollPitch {
  double roll_rad = 0.0;   ///< φ = asin(−n·l) [rad]
  double pitch_rad = 0.0;  ///< θ = atan2(n·f, n_z), nose down positive [rad]
};

/// Roll and pitch of a robot with yaw `yaw_rad` standing on the plane of unit normal `n`.
RollPitch roll_pitch_on_plane(const Eigen::Vector3d& n, double yaw_rad);

/// Slope term of Eq. 16 in degrees: max(|φ|, |θ|) at the heading (cos ψ, sin ψ), or the
/// yaw-free acos(n_z) when `conventional`. The larger of |φ| and |θ| is picked by
/// comparing tangents, so one arctangent (a polynomial one, within about 2 ulp of atan) is
/// all the trigonometry there is.
/// @param n unit normal with n_z ≥ 0
double slope_deg(const Eigen::Vector3d& n, double cos_yaw, double sin_yaw, bool conventional);

/// Traversability index τ (Eq. 16) of a fitted patch for a robot heading ψ.
/// @param normal       unit plane normal, n_z ≥ 0
/// @param residual_m2  σ = s3² [m²] (converted to mm² here, as Eq. 16 needs)
/// @param count        N, seen cells in the patch (> 0)
/// @param cos_yaw, sin_yaw  cos ψ, sin ψ of the heading
/// @param params       F1, F2 and the conventional switch
/// @return τ (dimensionless)
double traversability_index(const Eigen::Vector3d& normal, double residual_m2, int count, double cos_yaw,
                            double sin_yaw, const TraversabilityParams& params);

/// Traversability index τ (Eq. 16) of a plane fit at yaw `yaw_rad`; NaN if the fit has
/// fewer than min_seen_cells(params) points.
double traversability_index(const PlaneFit& fit, double yaw_rad, const TraversabilityParams& params);

/// Fits the plane of every patch whose centre lies in a rectangle of a grid, from moments
/// of the patch gathered with separable box sums (no per-patch loop over cells).
///
/// The moments Σ1, Σu, Σv, Σh, Σuu, Σuv, Σvv, Σuh, Σvh, Σhh of each patch are summed about
/// the patch centre (u, v integer cell offsets, exact) with heights taken relative to the
/// mean seen height of the cells involved and scaled to cell units (limits cancellation).
/// The smallest eigenpair of each centred 3×3 scatter — the exact TLS normal and s3² — is
/// found for a whole row of patches at once (Newton on the characteristic polynomial, two
/// patches per SSE2 instruction), with smallest_eigenpair() for any patch that fails the
/// acceptance checks (docs/traversability.md). Buffers are kept between calls: after the
/// first call of a given size, fit() allocates nothing.
class PatchFitter {
 public:
  /// @param patch_half_size L ≥ 1 [cells]
  explicit PatchFitter(int patch_half_size = 4);

  /// Fits the patches centred on rows [row0, row0+rows) × columns [col0, col0+cols).
  ///
  /// A centre whose patch leaves the grid gets count −1; a patch with fewer than
  /// `min_count` seen cells keeps its count and gets a NaN normal and residual.
  /// @param elevation    heights [m]; ignored (may be NaN) where `seen` is 0
  /// @param seen         nonzero where the cell has been seen, same shape as elevation
  /// @param cell_size_m  cell size [m] (> 0)
  /// @param row0, col0   first centre cell of the rectangle
  /// @param rows, cols   size of the rectangle [cells] (≥ 0, inside the grid)
  /// @param min_count    fewest seen cells for a fit (clamped to ≥ 3)
  void fit(const Eigen::Ref<const GridD>& elevation, const Eigen::Ref<const GridU8>& seen, double cell_size_m,
           int row0, int col0, int rows, int cols, int min_count);

  int patch_half_size() const { return half_; }
  int rows() const { return rows_; }  ///< rows of the last fitted rectangle
  int cols() const { return cols_; }  ///< columns of the last fitted rectangle

  /// Per-centre results of the last fit, row-major over the rectangle (index r·cols + c).
  const std::vector<double>& normal_x() const { return nx_; }
  const std::vector<double>& normal_y() const { return ny_; }
  const std::vector<double>& normal_z() const { return nz_; }      ///< ≥ 0
  const std::vector<double>& residual_m2() const { return res_; }  ///< s3² [m²]
  const std::vector<int>& count() const { return count_; }         ///< seen cells, −1 if no patch

  /// Result for the centre (r, c) of the rectangle as a PlaneFit (NaN normal if unfitted).
  PlaneFit plane(int r, int c) const;
  /// Number of patches that needed the fallback eigensolver in the last fit.
  int fallback_count() const { return fallbacks_; }

 private:
  int half_;
  int rows_ = 0;
  int cols_ = 0;
  int fallbacks_ = 0;
  // Horizontal pass products: per grid row, per centre column.
  std::vector<double> mask_table_;  // (Σ1, Σk, Σk²) of each seen-bit pattern of a patch row
  std::vector<double> w_, hw_;      // seen (0/1) and height channels of the strip
  std::vector<std::uint8_t> seen_;
  std::vector<double> a0_, a1_, b0_, w0_, w1_, w2_;
  std::vector<double> scratch_;  // per-row moments and batch-solve state
  // Per-centre results.
  std::vector<double> nx_, ny_, nz_, res_;
  std::vector<int> count_;
};

/// TI (Eq. 16) of every patch of a PatchFitter's last fit, patch i (row-major over the
/// fitted rectangle) evaluated at its own heading (cos_yaw[i], sin_yaw[i]); NaN where the
/// patch has fewer than min_seen_cells(params) seen cells or none at all. Two patches per
/// instruction on x86-64; the same arithmetic as traversability_index().
/// @param fitter   fitted patches (rows()·cols() of them)
/// @param cos_yaw, sin_yaw  per-patch heading, rows()·cols() values each
/// @param params   F1, F2, N_min, conventional switch
/// @param ti       out: rows()·cols() values
void evaluate_traversability(const PatchFitter& fitter, const double* cos_yaw, const double* sin_yaw,
                             const TraversabilityParams& params, double* ti);

/// TI (Eq. 16) of every cell of a grid for one heading (`ptinav.core.traversability`,
/// docs/conventions.md).
/// @param elevation   heights [m]
/// @param seen        nonzero where seen, same shape
/// @param cell_size_m cell size [m]
/// @param yaw_rad     heading ψ of the robot for every cell [rad]
/// @param params      patch size, weights, N_min, conventional switch
/// @param out         same shape as elevation: τ, NaN where the patch leaves the grid or
///                    has fewer than N_min seen cells
void traversability(const Eigen::Ref<const GridD>& elevation, const Eigen::Ref<const GridU8>& seen,
                    double cell_size_m, double yaw_rad, const TraversabilityParams& params,
                    Eigen::Ref<GridD> out);

}  // namespace ptinav
