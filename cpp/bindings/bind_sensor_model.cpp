#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include "bindings.hpp"
#include "ptinav/sensor_model.hpp"

namespace py = pybind11;

namespace ptinav::bindings {

void define_sensor_model(py::module_& m) {
  py::class_<Pose>(m, "_Pose")
      .def(py::init<>())
      .def(py::init([](double x, double y, double z, double roll, double pitch, double yaw) {
             return Pose{x, y, z, roll, pitch, yaw};
           }),
           py::arg("x"), py::arg("y"), py::arg("z"), py::arg("roll"), py::arg("pitch"), py::arg("yaw"))
      .def_readwrite("x", &Pose::x)
      .def_readwrite("y", &Pose::y)
      .def_readwrite("z", &Pose::z)
      .def_readwrite("roll", &Pose::roll)
      .def_readwrite("pitch", &Pose::pitch)
      .def_readwrite("yaw", &Pose::yaw);

  py::class_<MountParams>(m, "_MountParams")
      .def(py::init<>())
      .def_readwrite("bracket_x_m", &MountParams::bracket_x_m)
      .def_readwrite("bracket_z_m", &MountParams::bracket_z_m)
      .def_readwrite("tilt_rad", &MountParams::tilt_rad)
      .def_readwrite("receiver_x_m", &MountParams::receiver_x_m)
      .def_readwrite("receiver_z_m", &MountParams::receiver_z_m);

  m.def(
      "scan_to_points",
      [](const Pose& pose, const MountParams& mount, const Eigen::VectorXd& ranges,
         const Eigen::VectorXd& bearings) {
        Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> out(ranges.size(), 3);
        scan_to_points(pose, mount, ranges, bearings, out);
        return out;
      },
      py::arg("pose"), py::arg("mount"), py::arg("ranges"), py::arg("bearings"),
      "Eq. 11: ranges [m] at bearings [rad] to points (n, 3) in the navigation frame [m].");

  m.def(
      "height_partials",
      [](const Pose& pose, const MountParams& mount, double range, double bearing) {
        const HeightPartials d = height_partials(pose, mount, range, bearing);
        return py::make_tuple(d.dz_drange, d.dz_droll, d.dz_dpitch, d.dz_dyaw);
      },
      py::arg("pose"), py::arg("mount"), py::arg("range"), py::arg("bearing"),
      "Analytic (dz/dl, dz/droll, dz/dpitch, dz/dyaw) of Eq. 11.");
}

}  // namespace ptinav::bindings
