#include "ptinav/sim/lms200.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace ptinav::sim {

LmsMeasurement measure_scan(const ScanReturns& cast, int first_beam, const std::vector<double>& normals,
                            const LmsDeviceParams& params) {
  const size_t n = normals.size();
  const size_t n_cast = cast.range_m.size();
  if (first_beam < 0 || static_cast<size_t>(first_beam) + n_cast > n) {
    throw std::invalid_argument("measure_scan: the cast beams do not fit into the scan");
  }
  const double nan = std::numeric_limits<double>::quiet_NaN();
  // Values from limit_mm on are codes: min(8183, ⌊max_range·1000 + 1e-6⌋ + 1).
  const double limit_mm = std::min(static_cast<double>(kLmsFirstErrorCodeMm),
                                   std::floor(params.max_range_m * 1000.0 + 1e-6) + 1.0);
  LmsMeasurement out;
  out.ranges.resize(n);
  out.reflectivity.resize(n);
  out.valid.resize(n);
  out.range_mm.resize(n);
  out.true_ranges.resize(n);
  out.mixed.resize(n);
  for (size_t i = 0; i < n; ++i) {
    const bool in = i >= static_cast<size_t>(first_beam) && i < first_beam + n_cast;
    const size_t k = in ? i - first_beam : 0;
    const double true_range = in ? cast.range_m[k] : nan;
    const double remission = in ? cast.remission[k] : 0.0;
    const bool echo = in && cast.echo[k] != 0;
    const bool mixed = in && cast.mixed[k] != 0;
    const double measured = true_range + params.range_noise_std_m * normals[i];
    const double refl = std::clamp(std::nearbyint(255.0 * remission), 0.0, 255.0);
    // max(measured, 0) propagating NaN, as numpy.maximum.
    const double clipped = std::isnan(measured) ? measured : (measured < 0.0 ? 0.0 : measured);
    const double mm = std::nearbyint(clipped * 1000.0);
    const bool valid = echo && mm < limit_mm;
    const std::uint16_t code = valid ? static_cast<std::uint16_t>(mm) : kLmsNoEchoMm;
    out.range_mm[i] = code;
    out.ranges[i] = params.quantize_mm ? code / 1000.0 : (valid ? measured : kLmsNoEchoMm / 1000.0);
    out.reflectivity[i] = valid ? static_cast<std::uint8_t>(refl) : 0;
    out.valid[i] = valid ? 1 : 0;
    out.true_ranges[i] = echo ? true_range : nan;
    out.mixed[i] = (mixed && valid) ? 1 : 0;
  }
  return out;
}

}  // namespace ptinav::sim
