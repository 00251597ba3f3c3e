#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "bindings.hpp"
#include "ptinav/navigation_cycle.hpp"

namespace py = pybind11;

namespace ptinav::bindings {

namespace {

using GyroBlock = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;
using EncoderBlock = Eigen::Matrix<double, Eigen::Dynamic, 2, Eigen::RowMajor>;

py::dict diagnostics_to_dict(const CycleDiagnostics& g) {
  py::dict d;
  d["t_s"] = g.t_s;
  d["pose"] = py::make_tuple(g.pose.x, g.pose.y, g.pose.z, g.pose.roll, g.pose.pitch, g.pose.yaw);
  d["scans"] = g.scans;
  d["returns_used"] = g.returns_used;
  d["returns_invalid"] = g.returns_invalid;
  d["returns_isolated"] = g.returns_isolated;
  d["mixed_pixels_removed"] = g.mixed_pixels_removed;
  d["returns_registered"] = g.returns_registered;
  d["inconsistent_hits"] = g.inconsistent_hits;
  d["map_cells_removed"] = g.map_cells_removed;
  d["map_cells_changed"] = g.map_cells_changed;
  d["pose_clamped"] = g.pose_clamped;
  d["rgc_cell"] = py::make_tuple(g.rgc_cell.i, g.rgc_cell.j);
  d["histogram"] = Eigen::VectorXd(g.histogram);
  d["clearance_free_m"] = g.clearance.free_m;
  d["clearance_blocked"] = g.clearance.blocked;
  d["clearance_reason"] = g.clearance.reason;
  d["clearance_pivot_free"] = g.clearance.pivot_free;
  d["search_mode"] = g.search_mode;
  d["search_side"] = g.search_side;
  d["search_legs"] = g.search_legs;
  d["route_has_route"] = g.route.has_route;
  d["route_exhausted"] = g.route.exhausted;
  d["route_target"] = py::make_tuple(g.route.target.x(), g.route.target.y());
  d["route_cost_m"] = g.route.cost_m;
  d["route_plan_cells"] = g.route.plan_cells;
  d["route_obstacle_cells"] = g.route.obstacle_cells;
  d["route_probed_cells"] = g.route.probed_cells;
  d["route_plan_s"] = g.route.plan_s;
  d["preprocess_s"] = g.preprocess_s;
  d["register_s"] = g.register_s;
  d["window_s"] = g.window_s;
  d["histogram_s"] = g.histogram_s;
  d["steering_s"] = g.steering_s;
  d["total_s"] = g.total_s;
  return d;
}

}  // namespace

void define_navigation_cycle(py::module_& m) {
  py::class_<ScanLayout>(m, "_ScanLayout")
      .def(py::init<>())
      .def_readwrite("beams", &ScanLayout::beams)
      .def_readwrite("first_bearing_rad", &ScanLayout::first_bearing_rad)
      .def_readwrite("angular_step_rad", &ScanLayout::angular_step_rad)
      .def_readwrite("first_used_beam", &ScanLayout::first_used_beam)
      .def_readwrite("last_used_beam", &ScanLayout::last_used_beam)
      .def_readwrite("scan_period_s", &ScanLayout::scan_period_s);

  // The stage groups are the private parameter types bound by the other stages' files.
  py::class_<NavigationParams>(m, "_NavigationParams")
      .def(py::init<>())
      .def_readwrite("scans_per_cycle", &NavigationParams::scans_per_cycle)
      .def_readwrite("scan", &NavigationParams::scan)
      .def_readwrite("mount", &NavigationParams::mount)
      .def_readwrite("segmenter", &NavigationParams::segmenter)
      .def_readwrite("mixed_pixel", &NavigationParams::mixed_pixel)
      .def_readwrite("map", &NavigationParams::map)
      .def_readwrite("traversability", &NavigationParams::traversability)
      .def_readwrite("histogram", &NavigationParams::histogram)
      .def_readwrite("clearance", &NavigationParams::clearance)
      .def_readwrite("steering", &NavigationParams::steering)
      .def_readwrite("search", &NavigationParams::search)
      .def_readwrite("route", &NavigationParams::route)
      .def_readwrite("pose", &NavigationParams::pose);

  py::class_<NavigationCycle>(m, "_NavigationCycle")
      .def(py::init([](const NavigationParams& p) {
             try {
               return std::make_unique<NavigationCycle>(p);
             } catch (const std::invalid_argument& e) {
               throw py::value_error(e.what());
             }
           }),
           py::arg("params"))
      .def("reset", &NavigationCycle::reset, py::arg("start"), py::arg("t"), py::arg("goal_x"),
           py::arg("goal_y"))
      .def("set_goal", &NavigationCycle::set_goal, py::arg("goal_x"), py::arg("goal_y"))
      .def(
          "run",
          [](NavigationCycle& self, const Eigen::Ref<const Eigen::VectorXd>& scan_times,
             const Eigen::Ref<const ScanBlockD>& ranges, const Eigen::Ref<const ScanBlockD>& reflectivity,
             const Eigen::Ref<const ScanBlockMask>& valid, const Eigen::Ref<const Eigen::VectorXd>& gyro_t,
             const Eigen::Ref<const GyroBlock>& gyro_rates,
             const Eigen::Ref<const Eigen::VectorXd>& encoder_t,
             const Eigen::Ref<const EncoderBlock>& encoder_lr) {
            CycleResult r;
            {
              // One call per cycle; the GIL is released while the core works.
              py::gil_scoped_release release;
              for (Eigen::Index i = 0; i < gyro_t.size(); ++i) {
                self.add_gyro(gyro_t[i], gyro_rates.row(i).transpose());
              }
              for (Eigen::Index i = 0; i < encoder_t.size(); ++i) {
                self.add_encoders(encoder_t[i], encoder_lr(i, 0), encoder_lr(i, 1));
              }
              r = self.run(scan_times, ranges, reflectivity, valid);
            }
            // The command is the private steering type bound in bind_steering.cpp.
            return py::make_tuple(r.command, diagnostics_to_dict(r.diagnostics));
          },
          py::arg("scan_times"), py::arg("ranges"), py::arg("reflectivity"), py::arg("valid"),
          py::arg("gyro_t"), py::arg("gyro_rates"), py::arg("encoder_t"), py::arg("encoder_lr"))
      .def("pose", [](const NavigationCycle& self) { return self.pose_estimator().pose(); })
      .def(
          "pose_at", [](const NavigationCycle& self, double t) { return self.pose_estimator().pose_at(t); },
          py::arg("t"))
      .def("elevation_grid", [](const NavigationCycle& self) { return self.last_elevation_grid(); })
      .def("seen_grid", [](const NavigationCycle& self) { return self.last_seen_grid(); })
      .def("window_ti", [](const NavigationCycle& self) { return self.histogram().window_ti(); })
      .def("route_grid",
           [](const NavigationCycle& self) {
             const RoutePlanner::Grid g = self.route().grid();
             py::dict d;
             d["first_i"] = g.first_i;
             d["first_j"] = g.first_j;
             d["cell_m"] = self.route().plan_cell_m();
             py::array_t<std::uint8_t> kind({g.rows, g.cols});
             py::array_t<float> cost({g.rows, g.cols});
             std::copy(g.kind.begin(), g.kind.end(), kind.mutable_data());
             std::copy(g.cost_m.begin(), g.cost_m.end(), cost.mutable_data());
             d["kind"] = kind;
             d["cost_m"] = cost;
             return d;
           })
      .def("map_seen_cells",
           [](const NavigationCycle& self) {
             const SeenCells c = self.map().seen_cells();
             return py::make_tuple(c.i, c.j, c.elevation_m, c.certainty);
           })
      .def("map_memory_bytes", [](const NavigationCycle& self) { return self.map().memory_bytes(); })
      .def("map_tile_count", [](const NavigationCycle& self) { return self.map().tile_count(); });
}

}  // namespace ptinav::bindings
