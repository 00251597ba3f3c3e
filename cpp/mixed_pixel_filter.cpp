#include "ptinav/mixed_pixel_filter.hpp"

#include <algorithm>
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
                              const Eigen::Ref<const Eigen::VectorXi>& labels, Eigen::Index start) {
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
    throw std::invalid_argument("MixedPixelParams.reflectivity_threshold: must be a finite number >= 0");
  }
  if (p.mixed_run_max_points < 0 || p.mixed_run_max_points > 180) {
    throw std::invalid_argument("MixedPixelParams.mixed_run_max_points: must lie in [0, 180] returns");
  }
}

namespace {

void check_inputs(const Eigen::Ref<const Eigen::VectorXd>& reflectivity,
                  const Eigen::Ref<const Eigen::VectorXi>& labels, const MixedPixelParams& params,
                  const Eigen::Ref<ScanMask>& keep) {
  const Eigen::Index n = labels.size();
  if (reflectivity.size() != n || keep.size() != n) {
    throw std::invalid_argument("filter_mixed_pixels: reflectivity, labels and keep differ in length");
  }
  validate(params);
  for (Eigen::Index i = 0; i < n; ++i) {
    if (labels[i] < kInvalid) {
      throw std::invalid_argument("filter_mixed_pixels: labels must be >= -2");
    }
  }
}

// The filter proper. With `marked`, keep[j] holds on entry whether segment return j is in
// a run of mixed pixels: such returns are judged as isolated ones and are no neighbour of
// others. The pass reads a return's mark before it writes that return's flag.
MixedPixelStats judge(const Eigen::Ref<const Eigen::VectorXd>& reflectivity,
                      const Eigen::Ref<const Eigen::VectorXi>& labels, const MixedPixelParams& params,
                      bool marked, Eigen::Ref<ScanMask> keep) {
  const Eigen::Index n = labels.size();
  auto isolated = [&](Eigen::Index j) {
    return labels[j] == kIsolated || (marked && labels[j] >= 0 && keep[j]);
  };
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
    if (!isolated(i)) {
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
    while (i < n && labels[i] != kInvalid && isolated(i)) ++i;
    const Eigen::Index b = i;
    const bool have_right = (b < n) && labels[b] >= 0;
    double right_value = 0.0;
    if (have_right) {
      const SegmentReflectivity s = summarise(reflectivity, labels, b);
      right_value = params.use_segment_mean ? s.mean : s.first;
    }
    for (Eigen::Index j = a; j < b; ++j) {
      if (labels[j] == kIsolated) ++stats.isolated;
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

}  // namespace

MixedPixelStats filter_mixed_pixels(const Eigen::Ref<const Eigen::VectorXd>& reflectivity,
                                    const Eigen::Ref<const Eigen::VectorXi>& labels,
                                    const MixedPixelParams& params, Eigen::Ref<ScanMask> keep) {
  check_inputs(reflectivity, labels, params, keep);
  if (params.mixed_run_max_points > 0) {
    throw std::invalid_argument(
        "filter_mixed_pixels: MixedPixelParams.mixed_run_max_points > 0 needs the scan's ranges");
  }
  return judge(reflectivity, labels, params, false, keep);
}

MixedPixelStats filter_mixed_pixels(const Eigen::Ref<const Eigen::VectorXd>& ranges_m,
                                    const Eigen::Ref<const Eigen::VectorXd>& reflectivity,
                                    const Eigen::Ref<const Eigen::VectorXi>& labels,
                                    const MixedPixelParams& params, Eigen::Ref<ScanMask> keep) {
  check_inputs(reflectivity, labels, params, keep);
  const Eigen::Index n = labels.size();
  if (ranges_m.size() != n) {
    throw std::invalid_argument("filter_mixed_pixels: ranges and labels differ in length");
  }
  const int max_run = params.mixed_run_max_points;
  if (max_run <= 0) return judge(reflectivity, labels, params, false, keep);
  // Mark the runs of mixed pixels in `keep` (true: a run), before judge() overwrites it
  // left to right; judge() reads a return's mark only before it writes that return.
  for (Eigen::Index j = 0; j < n; ++j) keep[j] = false;
  const double threshold = params.reflectivity_threshold;
  // Length of the segment that contains return j (a segment is one contiguous label run).
  auto segment_bounds = [&](Eigen::Index j, Eigen::Index& first, Eigen::Index& end) {
    first = j;
    while (first > 0 && labels[first - 1] == labels[j]) --first;
    end = j + 1;
    while (end < n && labels[end] == labels[j]) ++end;
  };
  // The neighbours of a short segment: the nearest segments longer than max_run on either
  // side, over isolated returns and other short segments (mixed pixels come in rows that
  // the segmenter may cut into several short segments); a gap or the border: none.
  auto long_neighbour = [&](Eigen::Index j, int step, Eigen::Index& first) {
    while (j >= 0 && j < n) {
      if (labels[j] == kInvalid) return false;
      if (labels[j] == kIsolated) {
        j += step;
        continue;
      }
      Eigen::Index f = 0, e = 0;
      segment_bounds(j, f, e);
      if (e - f > max_run) {
        first = f;
        return true;
      }
      j = step > 0 ? e : f - 1;
    }
    return false;
  };
  Eigen::Index i = 0;
  while (i < n) {
    if (labels[i] < 0) {
      ++i;
      continue;
    }
    const SegmentReflectivity seg = summarise(reflectivity, labels, i);
    Eigen::Index lf = 0, rf = 0;
    if (seg.end - i <= max_run && long_neighbour(i - 1, -1, lf) && long_neighbour(seg.end, +1, rf)) {
      const SegmentReflectivity left = summarise(reflectivity, labels, lf);
      const SegmentReflectivity right = summarise(reflectivity, labels, rf);
      const double lv = params.use_segment_mean ? left.mean : left.last;
      const double rv = params.use_segment_mean ? right.mean : right.first;
      const double sl = params.use_segment_mean ? seg.mean : seg.first;
      const double sr = params.use_segment_mean ? seg.mean : seg.last;
      const double l_range = ranges_m[left.end - 1], r_range = ranges_m[rf];
      const double lo = std::min(l_range, r_range), hi = std::max(l_range, r_range);
      bool between = std::isfinite(lo) && std::isfinite(hi);
      for (Eigen::Index j = i; between && j < seg.end; ++j) between = ranges_m[j] > lo && ranges_m[j] < hi;
      if (between && sl - lv > threshold && sr - rv > threshold) {
        for (Eigen::Index j = i; j < seg.end; ++j) keep[j] = true;
      }
    }
    i = seg.end;
  }
  return judge(reflectivity, labels, params, true, keep);
}

}  // namespace ptinav
