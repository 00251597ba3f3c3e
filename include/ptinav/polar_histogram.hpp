#pragma once
/// @file polar_histogram.hpp
/// Stage 6 — the polar traversability index (PTI) histogram (paper §6, Eqs. 17–20;
/// docs/polar-histogram.md).
///
/// The local window S* is the ws×ws cells centred on the RGC. Every cell of S* other
/// than the RGC lies in sector k = floor(ε/ξ) of its bearing ε = atan2(Δy, Δx) ∈ [0, 2π)
/// (Eqs. 17, 19); its TI is evaluated for that sector's heading ρ_k = k·ξ (what makes the
/// index polar); it adds m = τ²·(d_max − d) to h_k (Eqs. 18, 20), d its distance to the
/// RGC and d_max the distance to the corner cells of S*. h is in TI²·m.
///
/// Window decision: compute() takes a square grid of odd side G ≥ ws centred on the RGC
/// and uses its central ws×ws cells as S*; the cells around them only serve the patches.
/// A grid of side ws + 2L gives every window cell a complete patch; with a smaller grid
/// the outer window cells have no patch and count as unknown. A grid smaller than ws is
/// an error.

#include <cstdint>
#include <limits>
#include <vector>

#include <Eigen/Core>

#include "ptinav/traversability.hpp"

namespace ptinav {

/// Parameters of the PTI histogram (docs/polar-histogram.md).
struct PolarHistogramParams {
  int window_size = 55;     ///< ws: side of S* [cells], odd; 55 × 80 mm = 4.4 m
  int sectors = 72;         ///< n: number of sectors, ξ = 360°/n (72: 5°)
  double unknown_ti = 0.0;  ///< TI counted for a cell whose TI is unknown (0: adds nothing)
  /// Scale h_k by W̄/W_k, W_k = Σ (d_max − d) over the cells of sector k and W̄ its mean
  /// over the sectors. The grid hands the 5° sectors very unequal shares of cells (a
  /// sector holding an axis or a diagonal has up to 3× the weight of its neighbour), so
  /// the same terrain reads up to 3× higher in some directions; equalising removes that.
  /// Off by default: Eq. 20 as written.
  bool equalize_sectors = false;
  /// l: sector k reads the cells of the sectors k−l … k+l, each sector weighted l + 1 − |i|
  /// (0: its own cells only, Eq. 20). A 5° sector next to an axis or a diagonal of the grid
  /// holds no cell near the RGC (the one just below 0° starts 0.96 m out in the default
  /// window); its neighbours hold those cells [sectors]
  int pool_sectors = 0;
  /// f ∈ (0, 1]: sector k's (pooled) sum S_k is divided by max(K_k, f·W_k) instead of W_k,
  /// K_k the (pooled) weight of its cells whose TI is known, W_k that of all its cells, and
  /// then scaled to W̄ (equalize_sectors) or W_k. 1 (default): unknown cells add nothing
  /// (Eq. 20 as written). Below 1 a sector seen in part reads what its seen part
  /// reads, as if its unknown cells were like its known ones, as long as those hold at
  /// least f of its weight (below that they stand for f): the scanner's blind parts of a
  /// sector — beyond the crest of a ramp, up a steep ramp ahead of the scan line — no
  /// longer dilute a hill into a valley (docs/polar-histogram.md)
  double known_weight_floor = 1.0;
};

/// Checks a parameter set; throws std::invalid_argument naming the bad field.
void validate(const PolarHistogramParams& params);

/// Sector k = floor(ε/ξ) of the bearing ε = atan2(dy, dx) ∈ [0, 2π) (Eq. 19), with a
/// guard of 1e-9 sector so that bearings exactly on a border (the axes and diagonals of
/// the grid) land in the sector they open, not in its predecessor by rounding.
/// @param dx, dy offset from the RGC (any unit; not both 0)
/// @param sectors number of sectors
int sector_of_offset(double dx, double dy, int sectors);

/// The PTI histogram with its per-window geometry tables and reusable buffers.
///
/// Construction precomputes, for every cell of S*, its sector, its distance weight
/// d_max − d (in cells) and the heading of its sector; compute() then fits every patch
/// once (one plane serves whatever heading is asked) and evaluates each cell's TI only at
/// its own sector's heading. Not thread-safe: use one object per thread.
class PolarHistogram {
 public:
  explicit PolarHistogram(const PolarHistogramParams& params = {},
                          const TraversabilityParams& ti_params = {});

  /// PTI h_k (Eq. 20) of the window centred on the centre cell of the grid.
  /// @param elevation   square grid of heights [m], odd side G ≥ window_size
  /// @param seen        nonzero where seen, same shape
  /// @param cell_size_m cell size [m]
  /// @param h           out: `sectors` values [TI²·m]
  /// @param max_distance_m  cells farther than this from the RGC take no part (as if
  ///                    outside S*): the navigator passes the distance to the goal, so
  ///                    that what lies beyond the goal does not block the way to it
  ///                    (docs/polar-histogram.md); default: none
  /// @throws std::invalid_argument on a wrong grid or output size
  void compute(const Eigen::Ref<const GridD>& elevation, const Eigen::Ref<const GridU8>& seen,
               double cell_size_m, Eigen::Ref<Eigen::VectorXd> h,
               double max_distance_m = std::numeric_limits<double>::infinity());

  /// Eqs. 18–20 on given TIs: `ti_window` is ws×ws, each cell's TI already evaluated for
  /// its own sector's heading, NaN where unknown (counted as unknown_ti); the centre cell
  /// is skipped.
  /// @param ti_window   ws × ws TIs
  /// @param cell_size_m cell size [m] (distances d, d_max are in metres)
  /// @param h           out: `sectors` values [TI²·m]
  void accumulate(const Eigen::Ref<const GridD>& ti_window, double cell_size_m,
                  Eigen::Ref<Eigen::VectorXd> h) const;

  /// The polar TI of every window cell from the last compute() (ws × ws, NaN unknown,
  /// centre cell NaN): the traversability map of the paper's Fig. 6.
  const GridD& window_ti() const { return ti_; }
  /// Sector of every window cell (ws × ws, row-major like the grid; −1 at the centre).
  const Eigen::Matrix<int, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>& sector_table() const {
    return sector_;
  }
  /// d_max − d of every window cell in cells (ws × ws; 0 at the centre).
  const GridD& weight_table_cells() const { return weight_; }
  /// The factor applied to each h_k when every TI is known: W̄/W_k with
  /// equalize_sectors, else 1 (known_weight_floor < 1 raises it where TIs are unknown).
  const std::vector<double>& sector_scale() const { return scale_; }
  /// d_max in cells: distance from the RGC to the corner cells of S*.
  double max_distance_cells() const { return dmax_cells_; }
  /// ρ_k = k·ξ [rad]: the heading at which the TIs of sector k are evaluated.
  double sector_heading_rad(int k) const;
  /// Patch fits of the last compute(), over the window cells.
  const PatchFitter& fitter() const { return fitter_; }

  const PolarHistogramParams& params() const { return params_; }
  const TraversabilityParams& ti_params() const { return ti_params_; }

 private:
  PolarHistogramParams params_;
  TraversabilityParams ti_params_;
  double dmax_cells_ = 0.0;
  Eigen::Matrix<int, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> sector_;
  GridD weight_;
  std::vector<double> cos_cell_, sin_cell_;          // cos ρ_k, sin ρ_k of every cell's sector
  std::vector<double> scale_;                        // per-sector factor (equalize_sectors)
  std::vector<double> wsum_;                         // W_k in cells
  mutable std::vector<double> sum_, known_, wcall_;  // scratch: S_k, K_k and W_k of the last sum
  void sum_sectors(const double* ti, Eigen::Ref<Eigen::VectorXd> h, double cell_size_m,
                   double max_distance_cells = std::numeric_limits<double>::infinity()) const;
  PatchFitter fitter_;
  GridD ti_;
};

/// One-shot PTI (`ptinav.core.polar_histogram`, docs/conventions.md); builds a PolarHistogram
/// each call.
void polar_histogram(const Eigen::Ref<const GridD>& elevation, const Eigen::Ref<const GridU8>& seen,
                     double cell_size_m, const PolarHistogramParams& params,
                     const TraversabilityParams& ti_params, Eigen::Ref<Eigen::VectorXd> h);

}  // namespace ptinav
