#pragma once
/// @file lms200.hpp
/// The device side of the simulated SICK LMS 200 (docs/simulator.md, "LMS 200 beam
/// model"): range noise, millimetre quantisation, the range limit and the "no echo" code,
/// and the 8-bit reflectivity, applied to the noise-free echoes of cast_scan(). It is the
/// inner part of python/ptinav/sim/lidar.py (Lms200Model._measure without noise returns);
/// the random numbers come from the model's NumPy generator and are passed in, so that
/// the random stream is the model's own. Every operation is the one of the NumPy code, in
/// the same order, so the results are the same to the last bit.
///
/// This code belongs to the simulator: the navigation core never includes it.

#include <cstdint>
#include <vector>

#include "ptinav/sim/raycast.hpp"

namespace ptinav::sim {

/// mm-mode code for "no echo / measuring range exceeded".
inline constexpr int kLmsNoEchoMm = 8191;
/// Lowest mm-mode value that is not a distance.
inline constexpr int kLmsFirstErrorCodeMm = 8183;

/// Device parameters of the measurement.
struct LmsDeviceParams {
  double range_noise_std_m = 0.010;  ///< σ of the Gaussian range noise [m]
  double max_range_m = 8.183;        ///< farthest measurable range [m]
  bool quantize_mm = true;           ///< report whole millimetres, as the device does
};

/// One scan as the device reports it, per beam of the full scan.
struct LmsMeasurement {
  std::vector<double> ranges;              ///< [m]; the code in metres where not valid
  std::vector<std::uint8_t> reflectivity;  ///< 8-bit value (0 where not valid)
  std::vector<std::uint8_t> valid;         ///< 1 where the value is a distance
  std::vector<std::uint16_t> range_mm;     ///< mm-mode values (codes ≥ 8183)
  std::vector<double> true_ranges;         ///< noise-free range of each echo [m], NaN where none
  std::vector<std::uint8_t> mixed;         ///< ground truth: a valid mixed pixel
};

/// Turns the echoes of beams first_beam … first_beam + cast.size() − 1 of a scan of
/// `normals.size()` beams into the device's values; the beams not cast read "no echo".
///
/// @param cast        noise-free echoes of the cast beams (cast_scan)
/// @param first_beam  index of the first cast beam in the full scan
/// @param normals     one standard normal number per beam of the full scan
/// @param params      noise, range limit, quantisation
/// @throws std::invalid_argument if the cast beams do not fit into the scan
LmsMeasurement measure_scan(const ScanReturns& cast, int first_beam, const std::vector<double>& normals,
                            const LmsDeviceParams& params);

}  // namespace ptinav::sim
