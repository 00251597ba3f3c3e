// Stage 6b in the private module: the corridor check's parameters. The check itself runs
// inside NavigationCycle; its per-sector result comes back in the cycle's diagnostics.
#include <pybind11/pybind11.h>

#include "bindings.hpp"
#include "ptinav/clearance.hpp"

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
      .def_readwrite("require_seen_under_body", &ClearanceParams::require_seen_under_body)
      .def_readwrite("max_slope_deg", &ClearanceParams::max_slope_deg)
      .def_readwrite("max_roughness_mm2", &ClearanceParams::max_roughness_mm2)
      .def_readwrite("start_clear_length_m", &ClearanceParams::start_clear_length_m)
      .def_readwrite("start_clear_half_width_m", &ClearanceParams::start_clear_half_width_m);
  m.def(
      "validate_clearance_params", [](const ClearanceParams& p) { validate(p); }, py::arg("params"),
      "Raises ValueError naming the first bad field.");
}

}  // namespace ptinav::bindings
