#pragma once
// The private extension module ptinav._core: one file per pipeline stage, each with its
// define_<stage>() (numpy in, numpy out). Python users never see these types; the
// public face is python/ptinav/core/.

#include <pybind11/pybind11.h>

namespace ptinav::bindings {

void define_sensor_model(pybind11::module_& m);
void define_navigation_cycle(pybind11::module_& m);
void define_traversability(pybind11::module_& m);
void define_steering(pybind11::module_& m);
void define_clearance(pybind11::module_& m);
void define_terrain_map(pybind11::module_& m);
void define_pose_estimator(pybind11::module_& m);
void define_sim(pybind11::module_& m);
void define_scan(pybind11::module_& m);

}  // namespace ptinav::bindings
