#include "ptinav/scan_segmenter.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

namespace ptinav {

namespace {

void require(bool ok, const char* field, const char* rule) {
  if (!ok) throw std::invalid_argument(std::string("SegmenterParams.") + field + ": " + rule);
}

// Closes the process [start, end): a segment if long enough, isolated points otherwise
// (paper §4.1). Returns the next segment index.
int close_process(Eigen::Ref<Eigen::VectorXi>& labels, Eigen::Index start, Eigen::Index end, int min_points,
                  int next_segment) {
  const int32_t label = (end - start >= min_points) ? next_segment : kIsolated;
  for (Eigen::Index j = start; j < end; ++j) labels[j] = label;
  return (label == kIsolated) ? next_segment : next_segment + 1;
}

}  // namespace

void validate(const SegmenterParams& p) {
  require(std::isfinite(p.angular_step_rad) && p.angular_step_rad > 0.0 && p.angular_step_rad < kPi / 2.0,
          "angular_step_rad", "must lie in (0, pi/2) rad");
  require(std::isfinite(p.range_sigma_m) && p.range_sigma_m > 0.0, "range_sigma_m",
          "must be a finite number > 0 m");
  require(std::isfinite(p.process_sigma_m) && p.process_sigma_m >= 0.0, "process_sigma_m",
          "must be a finite number >= 0 m");
  require(std::isfinite(p.gate) && p.gate > 0.0, "gate", "must be a finite number > 0");
  require(p.min_segment_points >= 3, "min_segment_points", "must be >= 3");
}

int segment_scan(const Eigen::Ref<const Eigen::VectorXd>& ranges_m, const Eigen::Ref<const ScanMask>& valid,
                 const SegmenterParams& params, Eigen::Ref<Eigen::VectorXi> labels) {
  const Eigen::Index n = ranges_m.size();
  if (valid.size() != n || labels.size() != n) {
    throw std::invalid_argument("segment_scan: ranges, valid and labels differ in length");
  }
  validate(params);

  const double cos_delta = std::cos(params.angular_step_rad);
  const double range_var = params.range_sigma_m * params.range_sigma_m;
  const double process_var = params.process_sigma_m * params.process_sigma_m;
  const int min_points = params.min_segment_points;

  RangeLineEkf ekf;
  int segments = 0;
  Eigen::Index start = 0;  // first return of the current process
  Eigen::Index count = 0;  // returns in the current process (0: none open)

  for (Eigen::Index i = 0; i < n; ++i) {
    const double z = ranges_m[i];
    if (!valid[i] || !std::isfinite(z) || !(z > 0.0)) {
      // An invalid return ends the process and is dropped (docs/scan-preprocessing.md, decision 1).
      if (count > 0) segments = close_process(labels, start, i, min_points, segments);
      count = 0;
      labels[i] = kInvalid;
      continue;
    }
    if (count == 0) {
      start = i;
      count = 1;
      continue;
    }
    if (count == 1) {
      ekf.initialise(ranges_m[i - 1], z, params.range_sigma_m);  // x̂(2|2), P(2|2)
      count = 2;
      continue;
    }
    bool joins = ekf.predict(cos_delta, process_var);  // Eq. 7
    if (joins) {
      const double y = ekf.innovation(z);
      const double s = ekf.innovation_variance(range_var);
      joins = (y * y <= params.gate * s);  // ζ = y²/S ≤ ε (Eq. 8), without a division
      if (joins) ekf.update(y, s);         // Eqs. 9–10
    }
    if (joins) {
      ++count;
    } else {
      // The process ends at the previous return; this one starts the next
      // (paper §4.1; docs/scan-preprocessing.md, decision 3).
      segments = close_process(labels, start, i, min_points, segments);
      start = i;
      count = 1;
    }
  }
  if (count > 0) segments = close_process(labels, start, n, min_points, segments);
  return segments;
}

}  // namespace ptinav
