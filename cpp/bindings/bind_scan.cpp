// Stages 2 and 3 of the private module ptinav._core: EKF scan segmentation (Eqs. 1–10)
// and the mixed-pixel filter (paper §4.1). The public face is ptinav/core/scan.py.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include "bindings.hpp"
#include "ptinav/mixed_pixel_filter.hpp"
#include "ptinav/scan_segmenter.hpp"

namespace py = pybind11;

namespace ptinav::bindings {

void define_scan(py::module_& m) {
  py::class_<SegmenterParams>(m, "_SegmenterParams")
      .def(py::init<>())
      .def_readwrite("angular_step_rad", &SegmenterParams::angular_step_rad)
      .def_readwrite("range_sigma_m", &SegmenterParams::range_sigma_m)
      .def_readwrite("process_sigma_m", &SegmenterParams::process_sigma_m)
      .def_readwrite("gate", &SegmenterParams::gate)
      .def_readwrite("min_segment_points", &SegmenterParams::min_segment_points);

  py::class_<MixedPixelParams>(m, "_MixedPixelParams")
      .def(py::init<>())
      .def_readwrite("reflectivity_threshold", &MixedPixelParams::reflectivity_threshold)
      .def_readwrite("use_segment_mean", &MixedPixelParams::use_segment_mean)
      .def_readwrite("mixed_run_max_points", &MixedPixelParams::mixed_run_max_points);

  m.attr("LABEL_ISOLATED") = kIsolated;
  m.attr("LABEL_INVALID") = kInvalid;

  m.def(
      "segment_scan",
      [](const Eigen::Ref<const Eigen::VectorXd>& ranges, const Eigen::Ref<const ScanMask>& valid,
         const SegmenterParams& params) {
        Eigen::VectorXi labels(ranges.size());
        const int segments = segment_scan(ranges, valid, params, labels);
        return py::make_tuple(labels, segments);
      },
      py::arg("ranges"), py::arg("valid"), py::arg("params"),
      "Eqs. 1-10: (labels int32[n], number of segments) of ranges [m] in scan order.");

  m.def(
      "filter_mixed_pixels",
      [](const Eigen::Ref<const Eigen::VectorXd>& reflectivity,
         const Eigen::Ref<const Eigen::VectorXi>& labels, const MixedPixelParams& params) {
        ScanMask keep(labels.size());
        const MixedPixelStats s = filter_mixed_pixels(reflectivity, labels, params, keep);
        return py::make_tuple(keep, s.isolated, s.removed, s.invalid);
      },
      py::arg("reflectivity"), py::arg("labels"), py::arg("params"),
      "Paper 4.1: (keep bool[n], isolated, removed, invalid) from segment labels.");

  m.def(
      "preprocess_scan",
      [](const Eigen::Ref<const Eigen::VectorXd>& ranges, const Eigen::Ref<const ScanMask>& valid,
         const Eigen::Ref<const Eigen::VectorXd>& reflectivity, const SegmenterParams& segmenter,
         const MixedPixelParams& mixed_pixel) {
        Eigen::VectorXi labels(ranges.size());
        ScanMask keep(ranges.size());
        const int segments = segment_scan(ranges, valid, segmenter, labels);
        const MixedPixelStats s = filter_mixed_pixels(ranges, reflectivity, labels, mixed_pixel, keep);
        return py::make_tuple(labels, keep, segments, s.isolated, s.removed, s.invalid);
      },
      py::arg("ranges"), py::arg("valid"), py::arg("reflectivity"), py::arg("segmenter"),
      py::arg("mixed_pixel"),
      "Segment then filter one scan: (labels, keep, segments, isolated, removed, invalid).");
}

}  // namespace ptinav::bindings
