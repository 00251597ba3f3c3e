#include "ptinav/mixed_pixel_filter.hpp"

#include <cmath>
#include <stdexcept>

namespace ptinav {

namespace {

// Reflectivity summary of the segment that starts at `start`: its end (one past the last
// return), mean, and the reflectivity at either end.
struct SegmentReflectivity {
  Eigen::Index end = 0;
  double mean = 0.0;
  double first = 0.0;
  double last = 0.0;
};

SegmentReflectivity summarise(const Eigen::Ref<const Eigen::VectorXd>& refl,
                              const Eigen::Ref<const Eigen::VectorXi>& labels,
                              Eigen::Index start) {
  const Eigen::Index n = labels.size();
  const int label = labels[start];
  double sum = 0.0;
  Eigen::Index j = start;
  while (j < n && labels[j] == label) sum += refl[j++];
  SegmentReflectivity s;
  s.end = j;
  s.mean = sum / static_cast<double>(j - start);
  s.first = refl[start];
  s.last = refl[j - 1];
  return s;
}

}  // namespace

void validate(const MixedPixelParams& p) {
  if (!std::isfinite(p.reflectivity_threshold) || p.reflectivity_threshold < 0.0) {
    throw std::invalid_argument(
        "MixedPixelParams.reflectivity_threshold: must be a finite number >= 0");
  }
}

MixedPixelStats filter_mixed_pixels(const Eigen::Ref<const Eigen::VectorXd>& reflectivity,
                                    const Eigen::Ref<const Eigen::VectorXi>& labels,
                                    const MixedPixelParams& params, Eigen::Ref<ScanMask> keep) {
  const Eigen::Index n = labels.size();
  if (reflectivity.size() != n || keep.size() != n) {
    throw std::invalid_argument(
        "filter_mixed_pixels: reflectivity, labels and keep differ in length");
  }
  validate(params);
  for (Eigen::Index i = 0; i < n; ++i) {
    if (labels[i] < kInvalid) {
      throw std::invalid_argument("filter_mixed_pixels: labels must be >= -2");
    }
  }

  const double threshold = params.reflectivity_threshold;
  MixedPixelStats stats;
  bool have_left = false;  // a segment ends right before the current run
  double left_value = 0.0;

  Eigen::Index i = 0;
  while (i < n) {
    const int label = labels[i];
    if (label == kInvalid) {
      // A gap: the segment before it is no neighbour of what follows.
      keep[i] = false;
      ++stats.invalid;
      have_left = false;
      ++i;
      continue;
    }
    if (label >= 0) {
      const SegmentReflectivity s = summarise(reflectivity, labels, i);
      for (Eigen::Index j = i; j < s.end; ++j) keep[j] = true;
      have_left = true;
      left_value = params.use_segment_mean ? s.mean : s.last;
      i = s.end;
      continue;
    }
    // A maximal run [a, b) of isolated returns: every one of them has the same neighbours,
    // the segment ending at a − 1 (if any) and the one starting at b (if any).
    const Eigen::Index a = i;
    while (i < n && labels[i] == kIsolated) ++i;
    const Eigen::Index b = i;
    const bool have_right = (b < n) && labels[b] >= 0;
    double right_value = 0.0;
    if (have_right) {
      const SegmentReflectivity s = summarise(reflectivity, labels, b);
      right_value = params.use_segment_mean ? s.mean : s.first;
    }
    for (Eigen::Index j = a; j < b; ++j) {
      ++stats.isolated;
      const double rho = reflectivity[j];
      // Removed when it differs on every side that exists, and some side exists
      // (docs/scan-preprocessing.md, "Mixed-pixel and noise removal").
      const bool differs_left = !have_left || std::fabs(rho - left_value) > threshold;
      const bool differs_right = !have_right || std::fabs(rho - right_value) > threshold;
      const bool removed = (have_left || have_right) && differs_left && differs_right;
      keep[j] = !removed;
      if (removed) ++stats.removed;
    }
  }
  return stats;
}

}  // namespace ptinav
