// Stages 5 and 6 in the private module: traversability (Eqs. 15–16) and the PTI
// histogram (Eqs. 17–20). The Python wrappers (python/ptinav/core/traversability.py,
// polar_histogram.py) check every argument before it gets here.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include "bindings.hpp"
#include "ptinav/polar_histogram.hpp"
#include "ptinav/traversability.hpp"

namespace py = pybind11;

namespace ptinav::bindings {

namespace {
using GridDRef = Eigen::Ref<const GridD>;
using GridU8Ref = Eigen::Ref<const GridU8>;
}  // namespace

void define_traversability(py::module_& m) {
  py::class_<TraversabilityParams>(m, "_TraversabilityParams")
      .def(py::init<>())
      .def_readwrite("patch_half_size", &TraversabilityParams::patch_half_size)
      .def_readwrite("f1", &TraversabilityParams::f1)
      .def_readwrite("f2", &TraversabilityParams::f2)
      .def_readwrite("min_seen_fraction", &TraversabilityParams::min_seen_fraction)
      .def_readwrite("conventional", &TraversabilityParams::conventional);

  py::class_<PolarHistogramParams>(m, "_PolarHistogramParams")
      .def(py::init<>())
      .def_readwrite("window_size", &PolarHistogramParams::window_size)
      .def_readwrite("sectors", &PolarHistogramParams::sectors)
      .def_readwrite("unknown_ti", &PolarHistogramParams::unknown_ti)
      .def_readwrite("known_weight_floor", &PolarHistogramParams::known_weight_floor)
      .def_readwrite("pool_sectors", &PolarHistogramParams::pool_sectors)
      .def_readwrite("equalize_sectors", &PolarHistogramParams::equalize_sectors);

  m.def("min_seen_cells", &min_seen_cells, py::arg("params"), "N_min of a parameter set.");

  m.def(
      "fit_plane",
      [](const Eigen::Ref<const Points3>& points) {
        const PlaneFit fit = fit_plane(points);
        return py::make_tuple(Eigen::Vector3d(fit.normal), fit.residual_m2);
      },
      py::arg("points"), "TLS plane of (N, 3) points [m]: (unit normal with n_z >= 0, residual [m²]).");

  m.def(
      "traversability",
      [](GridDRef elevation, GridU8Ref seen, double cell_size_m, double yaw_rad,
         const TraversabilityParams& params) {
        GridD out(elevation.rows(), elevation.cols());
        {
          py::gil_scoped_release release;
          traversability(elevation, seen, cell_size_m, yaw_rad, params, out);
        }
        return out;
      },
      py::arg("elevation"), py::arg("seen"), py::arg("cell_size_m"), py::arg("yaw_rad"), py::arg("params"),
      "Eq. 16 for every cell at one heading; NaN where unknown.");

  m.def(
      "slope_deg",
      [](const Eigen::Vector3d& n, double yaw_rad, bool conventional) {
        return slope_deg(n, std::cos(yaw_rad), std::sin(yaw_rad), conventional);
      },
      py::arg("normal"), py::arg("yaw_rad"), py::arg("conventional"),
      "Slope term of Eq. 16 [deg] for a unit normal at a heading.");

  m.def(
      "roll_pitch_on_plane",
      [](const Eigen::Vector3d& n, double yaw_rad) {
        const RollPitch rp = roll_pitch_on_plane(n, yaw_rad);
        return py::make_tuple(rp.roll_rad, rp.pitch_rad);
      },
      py::arg("normal"), py::arg("yaw_rad"), "(roll, pitch) [rad] of a robot on a plane (Eq. 15).");

  py::class_<PolarHistogram>(m, "_PolarHistogram")
      .def(py::init<const PolarHistogramParams&, const TraversabilityParams&>(), py::arg("params"),
           py::arg("ti_params"))
      .def(
          "compute",
          [](PolarHistogram& self, GridDRef elevation, GridU8Ref seen, double cell_size_m) {
            Eigen::VectorXd h(self.params().sectors);
            {
              py::gil_scoped_release release;
              self.compute(elevation, seen, cell_size_m, h);
            }
            return h;
          },
          py::arg("elevation"), py::arg("seen"), py::arg("cell_size_m"), "Eqs. 17–20: h [TI²·m].")
      .def(
          "accumulate",
          [](const PolarHistogram& self, GridDRef ti_window, double cell_size_m) {
            Eigen::VectorXd h(self.params().sectors);
            self.accumulate(ti_window, cell_size_m, h);
            return h;
          },
          py::arg("ti_window"), py::arg("cell_size_m"), "Eqs. 18–20 on given per-sector TIs.")
      .def_property_readonly("window_ti", [](const PolarHistogram& self) { return GridD(self.window_ti()); })
      .def_property_readonly(
          "sector_table",
          [](const PolarHistogram& self) {
            return Eigen::Matrix<int, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>(self.sector_table());
          })
      .def_property_readonly("weight_table_cells",
                             [](const PolarHistogram& self) { return GridD(self.weight_table_cells()); })
      .def_property_readonly("max_distance_cells", &PolarHistogram::max_distance_cells)
      .def_property_readonly(
          "sector_scale",
          [](const PolarHistogram& self) {
            return Eigen::VectorXd(Eigen::Map<const Eigen::VectorXd>(
                self.sector_scale().data(), static_cast<Eigen::Index>(self.sector_scale().size())));
          })
      .def_property_readonly("fallback_count",
                             [](const PolarHistogram& self) { return self.fitter().fallback_count(); })
      .def("sector_heading_rad", &PolarHistogram::sector_heading_rad, py::arg("k"));

  m.def("sector_of_offset", &sector_of_offset, py::arg("dx"), py::arg("dy"), py::arg("sectors"),
        "Eqs. 17, 19: sector of an offset from the RGC.");
}

}  // namespace ptinav::bindings
