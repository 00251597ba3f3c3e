// The dead-reckoning pose estimator of the private module ptinav._core (paper §2).
// The public face is ptinav/core/pose_estimator.py.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <stdexcept>

#include "bindings.hpp"
#include "ptinav/pose_estimator.hpp"

namespace py = pybind11;

namespace ptinav::bindings {

namespace {

int query_code(PoseQuery q) {
  switch (q) {
    case PoseQuery::kInterpolated: return 0;
    case PoseQuery::kBefore: return 1;
    case PoseQuery::kAfter: return 2;
    case PoseQuery::kExtrapolated: return 3;
  }
  return 0;
}

using Rates = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;
using Travel = Eigen::Matrix<double, Eigen::Dynamic, 2, Eigen::RowMajor>;

}  // namespace

void define_pose_estimator(py::module_& m) {
  py::class_<PoseEstimatorParams>(m, "_PoseEstimatorParams")
      .def(py::init<>())
      .def_readwrite("history_s", &PoseEstimatorParams::history_s)
      .def_readwrite("max_extrapolation_s", &PoseEstimatorParams::max_extrapolation_s);

  m.attr("POSE_HISTORY_MAX_SAMPLES") = kMaxHistorySamples;

  py::class_<PoseEstimator>(m, "_PoseEstimator")
      .def(py::init<const PoseEstimatorParams&>(), py::arg("params"))
      .def("reset", &PoseEstimator::reset, py::arg("pose"), py::arg("t"))
      .def("started", &PoseEstimator::started)
      .def("add_gyro", &PoseEstimator::add_gyro, py::arg("t"), py::arg("rate"))
      .def(
          "add_gyro_samples",
          [](PoseEstimator& self, const Eigen::Ref<const Eigen::VectorXd>& t,
             const Eigen::Ref<const Rates>& rates) {
            if (t.size() != rates.rows()) {
              throw std::invalid_argument("add_gyro_samples: times and rates differ in length");
            }
            py::gil_scoped_release release;
            for (Eigen::Index k = 0; k < t.size(); ++k) self.add_gyro(t[k], rates.row(k).transpose());
          },
          py::arg("t"), py::arg("rates"),
          "Gyro samples in order; a bad one raises after the earlier ones were added.")
      .def("add_encoders", &PoseEstimator::add_encoders, py::arg("t"), py::arg("left"), py::arg("right"))
      .def(
          "add_encoder_samples",
          [](PoseEstimator& self, const Eigen::Ref<const Eigen::VectorXd>& t,
             const Eigen::Ref<const Travel>& travel) {
            if (t.size() != travel.rows()) {
              throw std::invalid_argument("add_encoder_samples: times and travel differ in length");
            }
            py::gil_scoped_release release;
            for (Eigen::Index k = 0; k < t.size(); ++k) self.add_encoders(t[k], travel(k, 0), travel(k, 1));
          },
          py::arg("t"), py::arg("travel"),
          "Encoder samples in order; a bad one raises after the earlier ones were added.")
      .def("pose", &PoseEstimator::pose)
      .def(
          "pose_at",
          [](const PoseEstimator& self, double t) {
            PoseQuery q = PoseQuery::kInterpolated;
            const Pose p = self.pose_at(t, &q);
            return py::make_tuple(p, query_code(q));
          },
          py::arg("t"), "(pose, status): 0 interpolated, 1 before, 2 after, 3 extrapolated.")
      .def(
          "poses_at",
          [](const PoseEstimator& self, const Eigen::Ref<const Eigen::VectorXd>& t) {
            Eigen::Matrix<double, Eigen::Dynamic, 6, Eigen::RowMajor> out(t.size(), 6);
            Eigen::Matrix<std::int8_t, Eigen::Dynamic, 1> status(t.size());
            {
              py::gil_scoped_release release;
              for (Eigen::Index k = 0; k < t.size(); ++k) {
                PoseQuery q = PoseQuery::kInterpolated;
                const Pose p = self.pose_at(t[k], &q);
                out.row(k) << p.x, p.y, p.z, p.roll, p.pitch, p.yaw;
                status[k] = static_cast<std::int8_t>(query_code(q));
              }
            }
            return py::make_tuple(out, status);
          },
          py::arg("t"), "(poses (n, 6) x y z roll pitch yaw, status int8[n]).")
      .def("earliest_time", &PoseEstimator::earliest_time)
      .def("latest_time", &PoseEstimator::latest_time)
      .def("last_gyro_time", &PoseEstimator::last_gyro_time)
      .def("last_encoder_time", &PoseEstimator::last_encoder_time)
      .def("distance_travelled", &PoseEstimator::distance_travelled);
}

}  // namespace ptinav::bindings
