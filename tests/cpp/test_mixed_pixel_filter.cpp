// Mixed-pixel and noise removal by reflectivity (paper §4.1): hand-built labels
// for the border and gap rules, and scans through the segmenter for the whole stage.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <vector>

#include "ptinav/mixed_pixel_filter.hpp"
#include "ptinav/scan_segmenter.hpp"

using namespace ptinav;

namespace {

Eigen::VectorXd vec(std::vector<double> v) {
  return Eigen::Map<Eigen::VectorXd>(v.data(), static_cast<Eigen::Index>(v.size()));
}
Eigen::VectorXi labels_of(std::vector<int> v) {
  return Eigen::Map<Eigen::VectorXi>(v.data(), static_cast<Eigen::Index>(v.size()));
}
ScanMask mask(std::vector<int> v) {
  ScanMask m(static_cast<Eigen::Index>(v.size()));
  for (size_t i = 0; i < v.size(); ++i) m[static_cast<Eigen::Index>(i)] = v[i] != 0;
  return m;
}

struct Filtered {
  ScanMask keep;
  MixedPixelStats stats;
};

Filtered run(const Eigen::VectorXd& refl, const Eigen::VectorXi& labels,
             const MixedPixelParams& p = MixedPixelParams{}) {
  Filtered f{ScanMask(labels.size()), {}};
  f.stats = filter_mixed_pixels(refl, labels, p, f.keep);
  return f;
}

// Front surface (beams 0–9, line at 2 m), one mixed pixel (beam 10, between the two
// surfaces), background (beams 11–20, line at 3 m). The segmenter labels 10 and 11
// isolated (see ScanSegmenter.ReturnThatBreaksTheLineStartsTheNextProcess).
Eigen::VectorXd mixed_pixel_ranges() {
  Eigen::VectorXd r(21);
  for (int k = 0; k < 21; ++k) r[k] = (k < 11 ? 2.0 : 3.0) / std::cos(deg2rad(k - 10));
  r[10] += 0.5;
  return r;
}

Filtered preprocess(const Eigen::VectorXd& r, const Eigen::VectorXd& refl) {
  Eigen::VectorXi labels(r.size());
  segment_scan(r, ScanMask::Constant(r.size(), true), SegmenterParams{}, labels);
  return run(refl, labels);
}

}  // namespace

TEST(MixedPixelFilter, MixedPixelWithAReflectivityJumpOnBothSidesIsRemoved) {
  // Front 100, background 120, the mixed pixel 200 (paper Fig. 3: much brighter than
  // both): |200 − 100| = 100 > 60 and |200 − 120| = 80 > 60.
  Eigen::VectorXd refl(21);
  for (int k = 0; k < 21; ++k) refl[k] = k < 10 ? 100.0 : 120.0;
  refl[10] = 200.0;
  const Filtered f = preprocess(mixed_pixel_ranges(), refl);
  for (int k = 0; k < 21; ++k) EXPECT_EQ(f.keep[k], k != 10) << "beam " << k;
  EXPECT_EQ(f.stats.isolated, 2);  // the mixed pixel and the first background return
  EXPECT_EQ(f.stats.removed, 1);
  EXPECT_EQ(f.stats.invalid, 0);
}

TEST(MixedPixelFilter, MixedPixelMatchingOneSideIsKept) {
  Eigen::VectorXd refl(21);
  for (int k = 0; k < 21; ++k) refl[k] = k < 10 ? 100.0 : 120.0;
  for (double rho : {150.0, 170.0, 40.0}) {  // within 60 of the front, or of the background
    refl[10] = rho;
    const Filtered f = preprocess(mixed_pixel_ranges(), refl);
    EXPECT_TRUE(f.keep.all()) << "reflectivity " << rho;
    EXPECT_EQ(f.stats.removed, 0);
  }
  refl[10] = 39.0;  // 61 below the front and 81 below the background: noise, removed
  EXPECT_FALSE(preprocess(mixed_pixel_ranges(), refl).keep[10]);
}

TEST(MixedPixelFilter, ADifferenceEqualToTheThresholdIsNotAJump) {
  const Eigen::VectorXi labels = labels_of({0, 0, 0, -1, 1, 1, 1});
  EXPECT_TRUE(run(vec({100, 100, 100, 160, 220, 220, 220}), labels).keep[3]);
  EXPECT_FALSE(run(vec({100, 100, 100, 160.5, 221, 221, 221}), labels).keep[3]);
}

TEST(MixedPixelFilter, OtherIsolatedPointsAreSkippedToFindTheNeighbours) {
  // Isolated 3 and 4 share the neighbours: segment 0 (100) on the left, 1 (120) on the right.
  const Filtered f =
      run(vec({100, 100, 100, 200, 110, 120, 120, 120}), labels_of({0, 0, 0, -1, -1, 1, 1, 1}));
  EXPECT_EQ(f.keep, mask({1, 1, 1, 0, 1, 1, 1, 1}));
  EXPECT_EQ(f.stats.isolated, 2);
  EXPECT_EQ(f.stats.removed, 1);
}

TEST(MixedPixelFilter, AtTheScanBorderTheOneExistingSideDecides) {
  const Eigen::VectorXi left_border = labels_of({-1, 0, 0, 0});
  EXPECT_EQ(run(vec({200, 100, 100, 100}), left_border).keep, mask({0, 1, 1, 1}));
  EXPECT_EQ(run(vec({130, 100, 100, 100}), left_border).keep, mask({1, 1, 1, 1}));
  const Eigen::VectorXi right_border = labels_of({0, 0, 0, -1, -1});
  EXPECT_EQ(run(vec({100, 100, 100, 30, 170}), right_border).keep, mask({1, 1, 1, 0, 0}));
}

TEST(MixedPixelFilter, BesideAGapTheOneExistingSideDecides) {
  // Segment 0 (200) lies beyond the invalid return: no neighbour of the isolated return 4,
  // whose only side is segment 1 (100). 200 differs from it by 100: removed.
  const Eigen::VectorXi labels = labels_of({0, 0, 0, -2, -1, 1, 1, 1});
  const Filtered f = run(vec({200, 200, 200, 0, 200, 100, 100, 100}), labels);
  EXPECT_EQ(f.keep, mask({1, 1, 1, 0, 0, 1, 1, 1}));
  EXPECT_EQ(f.stats.invalid, 1);
  EXPECT_EQ(f.stats.removed, 1);
  // The same on the other side of the point.
  const Eigen::VectorXi mirrored = labels_of({0, 0, 0, -1, -2, 1, 1, 1});
  EXPECT_EQ(run(vec({100, 100, 100, 200, 0, 200, 200, 200}), mirrored).keep, mask({1, 1, 1, 0, 0, 1, 1, 1}));
}

TEST(MixedPixelFilter, WithNoSegmentOnEitherSideTheIsolatedPointIsKept) {
  EXPECT_EQ(run(vec({0, 250, 0}), labels_of({-2, -1, -2})).keep, mask({0, 1, 0}));
  EXPECT_EQ(run(vec({0, 250}), labels_of({-1, -1})).keep, mask({1, 1}));
  const Filtered f =
      run(vec({100, 100, 100, 0, 250, 0, 100, 100, 100}), labels_of({0, 0, 0, -2, -1, -2, 1, 1, 1}));
  EXPECT_TRUE(f.keep[4]);
  EXPECT_EQ(f.stats.isolated, 1);
  EXPECT_EQ(f.stats.removed, 0);
  EXPECT_EQ(f.stats.invalid, 2);
}

TEST(MixedPixelFilter, SegmentMeanAndNearestPointCompareDifferently) {
  // Left segment 40, 40, 160: mean 80, nearest return 160. Isolated 170 at the right border.
  const Eigen::VectorXd refl = vec({40, 40, 160, 170});
  const Eigen::VectorXi labels = labels_of({0, 0, 0, -1});
  EXPECT_FALSE(run(refl, labels).keep[3]);  // |170 − 80| = 90 > 60
  MixedPixelParams nearest;
  nearest.use_segment_mean = false;
  EXPECT_TRUE(run(refl, labels, nearest).keep[3]);  // |170 − 160| = 10
  // On the right side the nearest return is the segment's first.
  EXPECT_TRUE(run(vec({170, 160, 40, 40}), labels_of({-1, 0, 0, 0}), nearest).keep[0]);
}

TEST(MixedPixelFilter, InvalidReturnsAreNeverKeptAndSegmentsAlwaysAre) {
  const Filtered f = run(vec({255, 0, 255, 7, 9}), labels_of({0, 0, 0, -2, -2}));
  EXPECT_EQ(f.keep, mask({1, 1, 1, 0, 0}));
  EXPECT_EQ(f.stats.invalid, 2);
  EXPECT_EQ(f.stats.isolated, 0);
}

TEST(MixedPixelFilter, NaNReflectivityNeverRemovesAReturn) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const Eigen::VectorXi labels = labels_of({0, 0, 0, -1, 1, 1, 1});
  EXPECT_TRUE(run(vec({100, 100, 100, nan, 120, 120, 120}), labels).keep.all());
  EXPECT_TRUE(run(vec({100, nan, 100, 250}), labels_of({0, 0, 0, -1})).keep.all());
}

// With noise at σ_r the 95 % gate splits a floor now and then, and a split can leave a
// return or two isolated; their reflectivity is the floor's, so the filter keeps them.
TEST(MixedPixelFilter, FalseBreaksOnANoisyFloorLoseNoReturn) {
  Eigen::VectorXd exact(151);
  for (int k = 0; k < 151; ++k) exact[k] = 2.63 / std::cos(deg2rad(k - 75));
  std::mt19937 rng(7);
  std::normal_distribution<double> range_noise(0.0, 0.010), refl_noise(0.0, 5.0);
  int isolated = 0;
  for (int scan = 0; scan < 50; ++scan) {
    Eigen::VectorXd r = exact, refl(151);
    for (int k = 0; k < 151; ++k) {
      r[k] += range_noise(rng);
      refl[k] = 128.0 + refl_noise(rng);
    }
    const Filtered f = preprocess(r, refl);
    EXPECT_TRUE(f.keep.all()) << "scan " << scan;
    isolated += f.stats.isolated;
  }
  EXPECT_GT(isolated, 0);  // the case this test is about did occur
}

TEST(MixedPixelFilter, BadInputIsRejected) {
  ScanMask keep(3);
  EXPECT_THROW(filter_mixed_pixels(vec({1, 2}), labels_of({0, 0, 0}), MixedPixelParams{}, keep),
               std::invalid_argument);
  EXPECT_THROW(filter_mixed_pixels(vec({1, 2, 3}), labels_of({0, 0, -3}), MixedPixelParams{}, keep),
               std::invalid_argument);
  MixedPixelParams bad;
  bad.reflectivity_threshold = -1.0;
  EXPECT_THROW(validate(bad), std::invalid_argument);
  bad.reflectivity_threshold = std::numeric_limits<double>::infinity();
  EXPECT_THROW(validate(bad), std::invalid_argument);
}

// Runs of mixed pixels (docs/scan-preprocessing.md, "Runs of mixed pixels"). The scan is
// the one that put 6 cm spikes on the foot of an open-sided 15.6° ramp in benchmark world
// 23012616 (t = 35.7 s): the robot beside the ramp looks across its side edge; street
// (returns 0–4, about 66), two mixed pixels (5–6, 255) half-way to the street, three more
// that the segmenter fits a line through (7–9, about 231), then the ramp's side face
// (10–15, about 130) nearer than both.
namespace {
Eigen::VectorXd foot_ranges() {
  return vec({2.765, 2.795, 2.830, 2.872, 2.990, 2.662, 2.677, 1.568, 1.557, 1.538, 1.369, 1.335, 1.310,
              1.297, 1.262, 1.250});
}
Eigen::VectorXd foot_reflectivity() {
  return vec({67, 66, 67, 66, 64, 255, 255, 225, 234, 234, 128, 128, 129, 129, 130, 130});
}
Eigen::VectorXi foot_labels() { return labels_of({0, 0, 0, 0, 0, -1, -1, 1, 1, 1, 2, 2, 2, 2, 2, 2}); }
Filtered run_with_ranges(const Eigen::VectorXd& r, const Eigen::VectorXd& refl, const Eigen::VectorXi& labels,
                         int max_run) {
  MixedPixelParams p;
  p.mixed_run_max_points = max_run;
  Filtered f{ScanMask(labels.size()), {}};
  f.stats = filter_mixed_pixels(r, refl, labels, p, f.keep);
  return f;
}
}  // namespace

TEST(MixedPixelFilter, ARunOfMixedPixelsBetweenTwoSurfacesIsRemoved) {
  // The paper's filter keeps all five: 5–6 match the bright run beside them, and 7–9 are a
  // segment.
  const Filtered paper = run_with_ranges(foot_ranges(), foot_reflectivity(), foot_labels(), 0);
  EXPECT_TRUE(paper.keep.all());
  EXPECT_EQ(paper.stats.removed, 0);
  const Filtered f = run_with_ranges(foot_ranges(), foot_reflectivity(), foot_labels(), 3);
  for (int k = 0; k < 16; ++k) EXPECT_EQ(f.keep[k], k < 5 || k > 9) << "return " << k;
  EXPECT_EQ(f.stats.removed, 5);
  EXPECT_EQ(f.stats.isolated, 2);  // the segmenter's isolated returns only
}

TEST(MixedPixelFilter, AThinBrightObjectInFrontOfItsBackgroundIsKept) {
  // A bright pole (180) three returns wide in front of darker ground (68) on both sides:
  // brighter than both, but nearer than both, so no mixed pixel.
  const Eigen::VectorXd r = vec({3.0, 3.01, 3.02, 3.03, 2.0, 2.0, 2.01, 3.06, 3.07, 3.08, 3.09});
  const Eigen::VectorXd refl = vec({68, 68, 68, 68, 180, 182, 181, 68, 68, 68, 68});
  const Eigen::VectorXi labels = labels_of({0, 0, 0, 0, 1, 1, 1, 2, 2, 2, 2});
  EXPECT_TRUE(run_with_ranges(r, refl, labels, 3).keep.all());
}

TEST(MixedPixelFilter, ARunLongerThanTheLimitOrWithoutTwoNeighboursIsKept) {
  // Four bright returns between the surfaces (five returns each): longer than a limit of 3.
  const Eigen::VectorXd r = vec({3.0, 3.0, 3.0, 3.0, 3.0, 2.5, 2.5, 2.5, 2.5, 2.0, 2.0, 2.0, 2.0, 2.0});
  const Eigen::VectorXd refl = vec({66, 66, 66, 66, 66, 240, 240, 240, 240, 130, 130, 130, 130, 130});
  const Eigen::VectorXi labels = labels_of({0, 0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2, 2, 2});
  EXPECT_TRUE(run_with_ranges(r, refl, labels, 3).keep.all());
  EXPECT_FALSE(run_with_ranges(r, refl, labels, 4).keep.segment(5, 4).any());
  // A gap on one side: that side is no neighbour, and the run is judged by nothing.
  const Eigen::VectorXi gap = labels_of({0, 0, 0, 0, -2, 1, 1, 1, 1, 2, 2, 2, 2, 2});
  EXPECT_TRUE(run_with_ranges(r, refl, gap, 4).keep.segment(5, 4).all());
  // A neighbour no longer than the limit is no neighbour either: the run and it are judged
  // against the segments beyond (here: the border, so nothing).
  const Eigen::VectorXi short_left = labels_of({-1, -1, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2, 2, 2});
  EXPECT_TRUE(run_with_ranges(r, refl, short_left, 4).keep.segment(5, 4).all());
}

TEST(MixedPixelFilter, MixedPixelsCutIntoSeveralShortSegmentsAreAllRemoved) {
  // Seen from 1.4 m beside the same ramp: street (60), three mixed pixels at 3.4–3.5 m
  // (255), three more at 1.4 m (214), then the side face (135) at 1.1 m. Each short run
  // shields the other from the paper's rule; judged against the long segments beyond, both go.
  const Eigen::VectorXd r =
      vec({4.00, 4.04, 4.08, 4.12, 3.37, 3.42, 3.50, 1.37, 1.39, 1.38, 1.09, 1.09, 1.07, 1.04});
  const Eigen::VectorXd refl = vec({60, 60, 59, 59, 255, 255, 255, 215, 214, 213, 135, 135, 136, 136});
  const Eigen::VectorXi labels = labels_of({0, 0, 0, 0, 1, 1, 1, 2, 2, 2, 3, 3, 3, 3});
  EXPECT_TRUE(run_with_ranges(r, refl, labels, 0).keep.all());
  const Filtered f = run_with_ranges(r, refl, labels, 3);
  for (int k = 0; k < 14; ++k) EXPECT_EQ(f.keep[k], k < 4 || k > 9) << "return " << k;
}

TEST(MixedPixelFilter, TheRunRuleNeedsTheRangesAndAValidLimit) {
  ScanMask keep(16);
  MixedPixelParams p;
  p.mixed_run_max_points = 3;
  EXPECT_THROW(filter_mixed_pixels(foot_reflectivity(), foot_labels(), p, keep), std::invalid_argument);
  EXPECT_THROW(filter_mixed_pixels(vec({1.0, 2.0}), foot_reflectivity(), foot_labels(), p, keep),
               std::invalid_argument);
  p.mixed_run_max_points = -1;
  EXPECT_THROW(validate(p), std::invalid_argument);
}
