#pragma once
/// @file mixed_pixel_filter.hpp
/// Stage 3 — removal of mixed pixels and noise by reflectivity (paper §4.1),
/// run on the labels of stage 2 (scan_segmenter.hpp). docs/scan-preprocessing.md records
/// every decision taken here and justifies the default threshold.

#include <Eigen/Core>

#include "ptinav/scan_segmenter.hpp"

namespace ptinav {

/// Parameters of the mixed-pixel filter (docs/scan-preprocessing.md, "Defaults").
struct MixedPixelParams {
  /// Largest reflectivity difference between an isolated return and a neighbouring segment
  /// that is still "the same surface" [device units: the 8-bit reflectivity of the LMS 2xx
  /// 0xC4 telegram, 0 … 255]. The paper's 300 is on a scale it does not define; 60 (about a
  /// quarter of full scale) is the project's choice, see docs/scan-preprocessing.md.
  double reflectivity_threshold = 60.0;
  /// Compare with the mean reflectivity of the neighbouring segment (the default);
  /// false: with the segment's return nearest to the isolated point (its end next to it).
  bool use_segment_mean = true;
  /// Runs of mixed pixels (docs/scan-preprocessing.md, "Runs of mixed pixels"): a segment
  /// of at most this many returns whose reflectivity exceeds both neighbouring segments'
  /// by more than `reflectivity_threshold` and whose ranges all lie between theirs is
  /// judged as isolated returns. 0 (the default): off, the paper's filter alone.
  int mixed_run_max_points = 0;
};

/// Per-scan counts of the filter (every removed point is counted).
struct MixedPixelStats {
  int isolated = 0;  ///< valid returns labelled kIsolated
  int removed = 0;   ///< isolated returns removed as mixed pixels or noise
  int invalid = 0;   ///< returns labelled kInvalid (never kept)
};

/// Throws std::invalid_argument naming the field unless the threshold is finite and ≥ 0.
void validate(const MixedPixelParams& params);

/// Marks the returns of one scan to keep (paper §4.1).
///
/// Segment returns are kept and invalid ones dropped. For an isolated return, the left
/// (right) neighbour is the nearest segment before (after) it in scan order, found by
/// walking outward over other isolated returns only: an invalid return or the scan border
/// reached first means that side has no neighbour (a gap hides what lies between, so the
/// segment beyond it is not a neighbour). With neighbours on both sides the return is
/// removed if |ρ − ρ_side| > threshold on both; with one neighbour that side decides
/// alone; with none the return is kept. ρ_side is the segment's mean reflectivity, or
/// (use_segment_mean = false) the reflectivity of its return nearest to the isolated one.
/// A comparison with a NaN reflectivity is never "different", so it never removes.
///
/// @param reflectivity  n reflectivity values [device units]
/// @param labels        n labels from segment_scan(): segment index ≥ 0 (a segment is a
///                      contiguous run of one index), kIsolated or kInvalid
/// @param params        filter parameters (throws std::invalid_argument if out of domain)
/// @param keep          out, n flags: true where the return is kept
/// @return the counts of isolated, removed and invalid returns
/// Throws std::invalid_argument if the lengths differ or a label is below kInvalid, or if
/// params.mixed_run_max_points > 0 (that rule needs the ranges: use the overload below).
/// Runs in O(n) without allocating.
MixedPixelStats filter_mixed_pixels(const Eigen::Ref<const Eigen::VectorXd>& reflectivity,
                                    const Eigen::Ref<const Eigen::VectorXi>& labels,
                                    const MixedPixelParams& params, Eigen::Ref<ScanMask> keep);

/// The same with the ranges [m] of the scan, which the rule of `mixed_run_max_points` needs:
/// a segment S of at most that many returns, with neighbouring segments L and R on both
/// sides (the nearest segments longer than that, found over isolated returns and other
/// short segments; a gap or the border: no neighbour), is a run of mixed pixels when its reflectivity
/// (mean, or per use_segment_mean the value at the end next to the neighbour) exceeds
/// both L's and R's by more than the threshold and every range of S lies strictly between
/// the range of L's return next to it and that of R's. Its returns are then judged as
/// isolated returns (above), against the nearest segments that are not runs themselves.
/// A mixed pixel's range lies between the two surfaces its spot straddles, and it
/// reflects more than either (paper §4.1, Fig. 3); an object in front of its background
/// is nearer than both sides, so it never matches. Runs without allocating, in O(n) plus,
/// per short segment, the stretch of short segments around it.
MixedPixelStats filter_mixed_pixels(const Eigen::Ref<const Eigen::VectorXd>& ranges_m,
                                    const Eigen::Ref<const Eigen::VectorXd>& reflectivity,
                                    const Eigen::Ref<const Eigen::VectorXi>& labels,
                                    const MixedPixelParams& params, Eigen::Ref<ScanMask> keep);

}  // namespace ptinav
