#include "bindings.hpp"

#include <Eigen/Core>

namespace py = pybind11;

PYBIND11_MODULE(_core, m) {
  m.doc() = "ptinav's compiled navigation core (private; use ptinav.core).";
  m.attr("__version__") = PTINAV_VERSION;
  m.attr("eigen_version") = std::to_string(EIGEN_WORLD_VERSION) + "." + std::to_string(EIGEN_MAJOR_VERSION) +
                            "." + std::to_string(EIGEN_MINOR_VERSION);
  ptinav::bindings::define_sensor_model(m);
  ptinav::bindings::define_traversability(m);
  ptinav::bindings::define_clearance(m);
  ptinav::bindings::define_steering(m);
  ptinav::bindings::define_terrain_map(m);
  ptinav::bindings::define_pose_estimator(m);
  ptinav::bindings::define_sim(m);
  ptinav::bindings::define_scan(m);
  ptinav::bindings::define_navigation_cycle(m);
}
