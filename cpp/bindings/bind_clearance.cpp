// Stages 6b and 8 in the private module: the corridor check's, the search's and the route's parameters. The
// check itself runs inside NavigationCycle; its per-sector result comes back in the cycle's diagnostics.
#include <pybind11/pybind11.h>

#include "bindings.hpp"
#include "ptinav/clearance.hpp"
#include "ptinav/route.hpp"
#include "ptinav/search.hpp"

namespace py = pybind11;

namespace ptinav::bindings {

void define_clearance(py::module_& m) {
  py::class_<ClearanceParams>(m, "_ClearanceParams")
      .def(py::init<>())
      .def_readwrite("enabled", &ClearanceParams::enabled)
      .def_readwrite("lookahead_m", &ClearanceParams::lookahead_m)
      .def_readwrite("min_free_m", &ClearanceParams::min_free_m)
      .def_readwrite("safety_margin_m", &ClearanceParams::safety_margin_m)
      .def_readwrite("body_half_width_m", &ClearanceParams::body_half_width_m)
      .def_readwrite("body_front_m", &ClearanceParams::body_front_m)
      .def_readwrite("pivot_radius_m", &ClearanceParams::pivot_radius_m)
      .def_readwrite("check_pivot", &ClearanceParams::check_pivot)
      .def_readwrite("require_seen_under_body", &ClearanceParams::require_seen_under_body)
      .def_readwrite("seen_half_width_m", &ClearanceParams::seen_half_width_m)
      .def_readwrite("max_slope_deg", &ClearanceParams::max_slope_deg)
      .def_readwrite("max_roughness_mm2", &ClearanceParams::max_roughness_mm2)
      .def_readwrite("roughness_patch_half_size", &ClearanceParams::roughness_patch_half_size)
      .def_readwrite("start_clear_length_m", &ClearanceParams::start_clear_length_m)
      .def_readwrite("start_clear_half_width_m", &ClearanceParams::start_clear_half_width_m);
  py::class_<SearchParams>(m, "_SearchParams")
      .def(py::init<>())
      .def_readwrite("enabled", &SearchParams::enabled)
      .def_readwrite("progress_m", &SearchParams::progress_m)
      .def_readwrite("stall_s", &SearchParams::stall_s)
      .def_readwrite("leg_m", &SearchParams::leg_m)
      .def_readwrite("open_sector_rad", &SearchParams::open_sector_rad)
      .def_readwrite("target_distance_m", &SearchParams::target_distance_m);
  py::class_<RouteParams>(m, "_RouteParams")
      .def(py::init<>())
      .def_readwrite("enabled", &RouteParams::enabled)
      .def_readwrite("cell_factor", &RouteParams::cell_factor)
      .def_readwrite("replan_period_s", &RouteParams::replan_period_s)
      .def_readwrite("unknown_cost", &RouteParams::unknown_cost)
      .def_readwrite("lookahead_m", &RouteParams::lookahead_m)
      .def_readwrite("margin_m", &RouteParams::margin_m)
      .def_readwrite("max_extent_m", &RouteParams::max_extent_m)
      .def_readwrite("probe_radius_m", &RouteParams::probe_radius_m)
      .def_readwrite("probe_time_s", &RouteParams::probe_time_s)
      .def_readwrite("give_up_s", &RouteParams::give_up_s)
      .def_readwrite("max_step_m", &RouteParams::max_step_m)
      .def_readwrite("low_step_radius_m", &RouteParams::low_step_radius_m)
      .def_readwrite("ramp_slope_deg", &RouteParams::ramp_slope_deg)
      .def_readwrite("pti_radius_m", &RouteParams::pti_radius_m);
  m.def(
      "validate_route_params", [](const RouteParams& p) { validate(p); }, py::arg("params"),
      "Raises ValueError naming the first bad field.");
  m.def(
      "validate_search_params", [](const SearchParams& p) { validate(p); }, py::arg("params"),
      "Raises ValueError naming the first bad field.");
  m.def(
      "validate_clearance_params", [](const ClearanceParams& p) { validate(p); }, py::arg("params"),
      "Raises ValueError naming the first bad field.");
}

}  // namespace ptinav::bindings
