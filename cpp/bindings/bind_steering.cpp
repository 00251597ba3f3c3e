// Stage 7 in the private module: VFH+-style steering on the PTI histogram. The Python
// wrapper (python/ptinav/core/steering.py) checks the arguments and turns commands into
// frozen dataclasses.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "bindings.hpp"
#include "ptinav/steering.hpp"

namespace py = pybind11;

namespace ptinav::bindings {

void define_steering(py::module_& m) {
  py::class_<SteeringParams>(m, "_SteeringParams")
      .def(py::init<>())
      .def_readwrite("sectors", &SteeringParams::sectors)
      .def_readwrite("threshold_low", &SteeringParams::threshold_low)
      .def_readwrite("threshold_high", &SteeringParams::threshold_high)
      .def_readwrite("wide_valley_sectors", &SteeringParams::wide_valley_sectors)
      .def_readwrite("target_weight", &SteeringParams::target_weight)
      .def_readwrite("yaw_weight", &SteeringParams::yaw_weight)
      .def_readwrite("previous_weight", &SteeringParams::previous_weight)
      .def_readwrite("max_speed_mps", &SteeringParams::max_speed_mps)
      .def_readwrite("stop_pti", &SteeringParams::stop_pti)
      .def_readwrite("max_turn_rate_radps", &SteeringParams::max_turn_rate_radps)
      .def_readwrite("max_accel_mps2", &SteeringParams::max_accel_mps2)
      .def_readwrite("max_turn_accel_radps2", &SteeringParams::max_turn_accel_radps2)
      .def_readwrite("heading_gain_per_s", &SteeringParams::heading_gain_per_s)
      .def_readwrite("turn_in_place_rad", &SteeringParams::turn_in_place_rad)
      .def_readwrite("pivot_speed_mps", &SteeringParams::pivot_speed_mps)
      .def_readwrite("goal_tolerance_m", &SteeringParams::goal_tolerance_m)
      .def_readwrite("slowdown_radius_m", &SteeringParams::slowdown_radius_m)
      .def_readwrite("blocked_turn_rate_radps", &SteeringParams::blocked_turn_rate_radps)
      .def_readwrite("max_climb_rad", &SteeringParams::max_climb_rad)
      .def_readwrite("climb_hysteresis_rad", &SteeringParams::climb_hysteresis_rad);

  m.def(
      "validate_steering_params", [](const SteeringParams& p) { validate(p); }, py::arg("params"),
      "Raises ValueError naming the first bad field.");

  py::class_<SteeringCommand>(m, "_SteeringCommand")
      .def_readonly("v_mps", &SteeringCommand::v_mps)
      .def_readonly("omega_radps", &SteeringCommand::omega_radps)
      .def_readonly("heading_rad", &SteeringCommand::heading_rad)
      .def_readonly("target_direction_rad", &SteeringCommand::target_direction_rad)
      .def_readonly("distance_to_goal_m", &SteeringCommand::distance_to_goal_m)
      .def_readonly("heading_pti", &SteeringCommand::heading_pti)
      .def_readonly("reached", &SteeringCommand::reached)
      .def_readonly("blocked", &SteeringCommand::blocked)
      .def_readonly("gave_up", &SteeringCommand::gave_up)
      .def_readonly("winning_valley", &SteeringCommand::winning_valley)
      .def_readonly("winning_valley_start", &SteeringCommand::winning_valley_start)
      .def_readonly("winning_valley_end", &SteeringCommand::winning_valley_end)
      .def_property_readonly("valleys",
                             [](const SteeringCommand& c) {
                               py::list out;
                               for (const Valley& v : c.valleys)
                                 out.append(py::make_tuple(v.start_sector, v.end_sector));
                               return out;
                             })
      .def_property_readonly("blocked_sectors",
                             [](const SteeringCommand& c) {
                               py::array_t<bool> out(static_cast<py::ssize_t>(c.blocked_sectors.size()));
                               auto a = out.mutable_unchecked<1>();
                               for (std::size_t k = 0; k < c.blocked_sectors.size(); ++k) {
                                 a(static_cast<py::ssize_t>(k)) = c.blocked_sectors[k] != 0;
                               }
                               return out;
                             })
      .def_readonly("candidate_headings_rad", &SteeringCommand::candidate_headings_rad)
      .def_readonly("threshold_low", &SteeringCommand::threshold_low)
      .def_readonly("threshold_high", &SteeringCommand::threshold_high)
      .def_readonly("climb_guard_sectors", &SteeringCommand::climb_guard_sectors)
      .def_readonly("clearance_sectors", &SteeringCommand::clearance_sectors)
      .def_readonly("free_distance_m", &SteeringCommand::free_distance_m)
      .def_readonly("pivot_blocked", &SteeringCommand::pivot_blocked);

  py::class_<Steering>(m, "_Steering")
      .def(py::init<const SteeringParams&>(), py::arg("params"))
      .def(
          "step",
          [](Steering& self, const Eigen::VectorXd& h, double x, double y, double yaw, double goal_x,
             double goal_y, double dt, double roll, double pitch) {
            Pose pose;
            pose.x = x;
            pose.y = y;
            pose.yaw = yaw;
            pose.roll = roll;
            pose.pitch = pitch;
            return self.step(h, pose, goal_x, goal_y, dt);
          },
          py::arg("h"), py::arg("x"), py::arg("y"), py::arg("yaw"), py::arg("goal_x"), py::arg("goal_y"),
          py::arg("dt"), py::arg("roll") = 0.0, py::arg("pitch") = 0.0, "One steering decision.")
      .def_static(
          "climb_on_own_plane",
          [](double roll, double pitch, double yaw, double heading) {
            Pose pose;
            pose.roll = roll;
            pose.pitch = pitch;
            pose.yaw = yaw;
            return climb_on_own_plane(pose, heading);
          },
          py::arg("roll"), py::arg("pitch"), py::arg("yaw"), py::arg("heading"),
          "Grade the robot would climb at `heading` on the plane it stands on [rad].")
      .def("reset", &Steering::reset)
      .def_property_readonly("last_v_mps", &Steering::last_v_mps)
      .def_property_readonly("last_omega_radps", &Steering::last_omega_radps);

  m.def(
      "find_valleys",
      [](const std::vector<std::uint8_t>& blocked) {
        py::list out;
        for (const Valley& v : find_valleys(blocked))
          out.append(py::make_tuple(v.start_sector, v.end_sector));
        return out;
      },
      py::arg("blocked"), "Circular runs of free sectors as (start, end) pairs.");
}

}  // namespace ptinav::bindings
