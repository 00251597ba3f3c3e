// Stage 6 — the polar traversability index histogram (paper §6, Eqs. 17–20).
#include "ptinav/polar_histogram.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "ptinav/frames.hpp"

namespace ptinav {

namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
// Bearings of integer cell offsets fall on a multiple of 5° only on the grid's axes and
// diagonals (the tangent of any other multiple of 5° is irrational), and there they are
// exact up to rounding; every other offset of a window stays far more than 1e-9 sector
// from a border.
constexpr double kBorderGuardSectors = 1.0e-9;
}  // namespace

void validate(const PolarHistogramParams& p) {
  if (p.window_size < 3 || p.window_size % 2 == 0) {
    throw std::invalid_argument("PolarHistogramParams.window_size: must be odd and >= 3, got " +
                                std::to_string(p.window_size));
  }
  if (p.sectors < 1) throw std::invalid_argument("PolarHistogramParams.sectors: must be >= 1");
  if (!std::isfinite(p.unknown_ti) || p.unknown_ti < 0.0) {
    throw std::invalid_argument("PolarHistogramParams.unknown_ti: must be finite and >= 0");
  }
  if (p.pool_sectors < 0 || 2 * p.pool_sectors >= p.sectors) {
    throw std::invalid_argument("PolarHistogramParams.pool_sectors: must be >= 0 and below half the sectors");
  }
  if (!(p.known_weight_floor > 0.0 && p.known_weight_floor <= 1.0)) {
    throw std::invalid_argument("PolarHistogramParams.known_weight_floor: must lie in (0, 1]");
  }
}

int sector_of_offset(double dx, double dy, int sectors) {
  // Eq. 17: ε = atan2(Δy, Δx) in [0, 2π); Eq. 19: k = int(ε/ξ).
  double eps = std::atan2(dy, dx);
  if (eps < 0.0) eps += kTwoPi;
  int k = static_cast<int>(std::floor(eps / (kTwoPi / sectors) + kBorderGuardSectors));
  if (k >= sectors) k -= sectors;
  if (k < 0) k = 0;
  return k;
}

PolarHistogram::PolarHistogram(const PolarHistogramParams& params, const TraversabilityParams& ti_params)
    : params_(params),
      ti_params_(ti_params),
      fitter_(ti_params.patch_half_size < 1 ? 1 : ti_params.patch_half_size) {
  validate(params_);
  validate(ti_params_);
  const int ws = params_.window_size, half = ws / 2, n = params_.sectors;
  // d_max: the RGC to the corner cells of S* (Eq. 18: m = 0 there).
  dmax_cells_ = std::sqrt(2.0) * half;
  sector_.resize(ws, ws);
  weight_.resize(ws, ws);
  ti_ = GridD::Constant(ws, ws, kNaN);
  for (int r = 0; r < ws; ++r) {
    for (int c = 0; c < ws; ++c) {
      const int dy = r - half, dx = c - half;  // rows go with +y, columns with +x
      if (dx == 0 && dy == 0) {
        sector_(r, c) = -1;
        weight_(r, c) = 0.0;
        continue;
      }
      sector_(r, c) = sector_of_offset(dx, dy, n);
      weight_(r, c) = dmax_cells_ - std::sqrt(static_cast<double>(dx * dx + dy * dy));
    }
  }
  // Per-sector weight sums W_k and the equalising factors W̄/W_k.
  std::vector<double> wsum(n, 0.0);
  for (int i = 0; i < ws * ws; ++i) {
    if (sector_.data()[i] >= 0) wsum[sector_.data()[i]] += weight_.data()[i];
  }
  double wmean = 0.0;
  for (double w : wsum) wmean += w / n;
  scale_.assign(n, 1.0);
  if (params_.equalize_sectors) {
    for (int k = 0; k < n; ++k) scale_[k] = wsum[k] > 0.0 ? wmean / wsum[k] : 1.0;
  }
  wsum_ = wsum;
  sum_.assign(n, 0.0);
  known_.assign(n, 0.0);
  wcall_.assign(n, 0.0);
  // Per-cell heading tables: the cell's TI is evaluated at ρ_k of its sector (the polar TI).
  std::vector<double> cos_k(n), sin_k(n);
  for (int k = 0; k < n; ++k) {
    cos_k[k] = std::cos(sector_heading_rad(k));
    sin_k[k] = std::sin(sector_heading_rad(k));
  }
  cos_cell_.assign(static_cast<std::size_t>(ws) * ws, 1.0);
  sin_cell_.assign(static_cast<std::size_t>(ws) * ws, 0.0);
  for (int i = 0; i < ws * ws; ++i) {
    const int k = sector_.data()[i];
    if (k < 0) continue;
    cos_cell_[i] = cos_k[k];
    sin_cell_[i] = sin_k[k];
  }
}

double PolarHistogram::sector_heading_rad(int k) const { return k * (kTwoPi / params_.sectors); }

void PolarHistogram::compute(const Eigen::Ref<const GridD>& elevation, const Eigen::Ref<const GridU8>& seen,
                             double cell_size_m, Eigen::Ref<Eigen::VectorXd> h, double max_distance_m) {
  const int ws = params_.window_size;
  const int g = static_cast<int>(elevation.rows());
  if (elevation.cols() != g) throw std::invalid_argument("PolarHistogram::compute: the grid must be square");
  if (g % 2 == 0)
    throw std::invalid_argument(
        "PolarHistogram::compute: the grid side must be odd (the RGC is its centre cell)");
  if (g < ws) {
    throw std::invalid_argument("PolarHistogram::compute: the grid (" + std::to_string(g) +
                                " cells) is smaller than the window (" + std::to_string(ws) + ")");
  }
  if (seen.rows() != g || seen.cols() != g)
    throw std::invalid_argument("PolarHistogram::compute: seen differs in shape");
  if (h.size() != params_.sectors)
    throw std::invalid_argument("PolarHistogram::compute: h must have `sectors` entries");
  if (!(cell_size_m > 0.0) || !std::isfinite(cell_size_m)) {
    throw std::invalid_argument("PolarHistogram::compute: cell_size_m must be finite and > 0");
  }

  const int n_min = min_seen_cells(ti_params_);
  const int off = (g - ws) / 2;
  // One plane per cell serves its sector's heading (Eq. 15 at ψ = ρ_k).
  fitter_.fit(elevation, seen, cell_size_m, off, off, ws, ws, n_min);

  // Eq. 16 of every window cell at the heading ρ_k of its own sector (per-cell tables).
  evaluate_traversability(fitter_, cos_cell_.data(), sin_cell_.data(), ti_params_, ti_.data());
  ti_(ws / 2, ws / 2) = kNaN;  // the RGC itself is not part of the histogram
  if (std::isnan(max_distance_m))
    throw std::invalid_argument("PolarHistogram::compute: max_distance_m is NaN");
  sum_sectors(ti_.data(), h, cell_size_m, max_distance_m / cell_size_m);
}

void PolarHistogram::accumulate(const Eigen::Ref<const GridD>& ti_window, double cell_size_m,
                                Eigen::Ref<Eigen::VectorXd> h) const {
  const int ws = params_.window_size;
  if (ti_window.rows() != ws || ti_window.cols() != ws) {
    throw std::invalid_argument("PolarHistogram::accumulate: ti_window must be window_size × window_size");
  }
  if (h.size() != params_.sectors)
    throw std::invalid_argument("PolarHistogram::accumulate: h must have `sectors` entries");
  if (!(cell_size_m > 0.0) || !std::isfinite(cell_size_m)) {
    throw std::invalid_argument("PolarHistogram::accumulate: cell_size_m must be finite and > 0");
  }
  const GridD ti = ti_window;  // contiguous, whatever the strides of the argument
  sum_sectors(ti.data(), h, cell_size_m);
}

void PolarHistogram::sum_sectors(const double* ti, Eigen::Ref<Eigen::VectorXd> h, double cell_size_m,
                                 double max_distance_cells) const {
  const int n = params_.window_size * params_.window_size;
  const int* sec = sector_.data();
  const double* wgt = weight_.data();
  const double unknown = params_.unknown_ti;
  const double floor = params_.known_weight_floor;
  const int pool = params_.pool_sectors;
  // A cell of weight d_max − d lies at d = d_max − weight; beyond max_distance_cells it
  // takes no part, exactly as a cell outside S* (the weight sums below see it neither).
  const bool truncated = max_distance_cells < dmax_cells_;
  const double min_weight = truncated ? dmax_cells_ - max_distance_cells - 1e-9 : -1.0;
  h.setZero();
  if (floor >= 1.0 && pool == 0 && !truncated) {
    for (int i = 0; i < n; ++i) {
      const int k = sec[i];
      if (k < 0) continue;  // the RGC
      const double tau = std::isnan(ti[i]) ? unknown : ti[i];
      h[k] += tau * tau * wgt[i];  // Eqs. 18, 20 (d in cells here; metres below)
    }
    for (int k = 0; k < params_.sectors; ++k) h[k] *= cell_size_m * scale_[k];
    return;
  }
  // S_k (unknown cells count unknown_ti) and K_k (known cells only) per sector.
  std::fill(sum_.begin(), sum_.end(), 0.0);
  std::fill(known_.begin(), known_.end(), 0.0);
  if (truncated) std::fill(wcall_.begin(), wcall_.end(), 0.0);
  for (int i = 0; i < n; ++i) {
    const int k = sec[i];
    if (k < 0) continue;
    if (truncated) {
      if (wgt[i] < min_weight) continue;
      wcall_[k] += wgt[i];
    }
    if (std::isnan(ti[i])) {
      sum_[k] += unknown * unknown * wgt[i];
    } else {
      sum_[k] += ti[i] * ti[i] * wgt[i];
      known_[k] += wgt[i];
    }
  }
  // Pool ±l sectors (weights l + 1 − |i|), divide by the known weight (at least f·W),
  // scale to W̄ (equalised: scale_ = W̄/W_k) or W_k (raw: scale_ = 1).
  // Truncated (max_distance_cells): W_k is that of the cells taking part, and the sum
  // reads as the mean τ² of those cells, scaled to the whole sector's weight as usual.
  const int ns = params_.sectors;
  const std::vector<double>& wpart = truncated ? wcall_ : wsum_;
  for (int k = 0; k < ns; ++k) {
    double s = 0.0, kn = 0.0, w = 0.0;
    for (int i = -pool; i <= pool; ++i) {
      const int j = ((k + i) % ns + ns) % ns;
      const double a = pool + 1 - std::abs(i);
      s += a * sum_[j];
      kn += a * known_[j];
      w += a * wpart[j];
    }
    const double denom = std::max(kn, floor * w);
    h[k] = denom > 0.0 ? cell_size_m * scale_[k] * wsum_[k] * s / denom : 0.0;
  }
}

void polar_histogram(const Eigen::Ref<const GridD>& elevation, const Eigen::Ref<const GridU8>& seen,
                     double cell_size_m, const PolarHistogramParams& params,
                     const TraversabilityParams& ti_params, Eigen::Ref<Eigen::VectorXd> h) {
  PolarHistogram ph(params, ti_params);
  ph.compute(elevation, seen, cell_size_m, h);
}

}  // namespace ptinav
