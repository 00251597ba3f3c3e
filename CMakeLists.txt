cmake_minimum_required(VERSION 3.18)
# The version lives in pyproject.toml; scikit-build-core passes it in.
if(DEFINED SKBUILD_PROJECT_VERSION)
  set(PTINAV_VERSION ${SKBUILD_PROJECT_VERSION})
else()
  set(PTINAV_VERSION 0.0.0)
endif()
project(ptinav VERSION ${PTINAV_VERSION} LANGUAGES CXX)

# Build switches (see README "Development").
option(PTINAV_BUILD_PYTHON "Build the pybind11 extension ptinav._core" ON)
option(PTINAV_BUILD_TESTS "Build the GoogleTest executables (never part of a wheel)" OFF)
option(PTINAV_BUILD_BENCHMARKS "Build the Google Benchmark micro-benchmarks in bench/ (never in CI or a wheel)" OFF)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)

if(PTINAV_BUILD_PYTHON)
  find_package(Python 3.9 REQUIRED COMPONENTS Interpreter Development.Module)
else()
  # Only needed for the cmeel-eigen fallback; optional.
  find_package(Python 3.9 QUIET COMPONENTS Interpreter)
endif()
include(eigen3)   # cmake/eigen3.cmake: Debian's Eigen first, cmeel-eigen second

# --- the navigation core: plain C++17 + Eigen, nothing of Python ---------------
file(GLOB PTINAV_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cpp/*.cpp)
add_library(ptinav_core STATIC ${PTINAV_CORE_SOURCES})
target_include_directories(ptinav_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(ptinav_core PUBLIC Eigen3::Eigen)
target_compile_options(ptinav_core PRIVATE -Wall -Wextra -Wpedantic)

# --- the simulator's hot loops: may use the core, the core never includes it ----
file(GLOB PTINAV_SIM_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cpp/sim/*.cpp)
if(PTINAV_SIM_SOURCES)
  add_library(ptinav_sim STATIC ${PTINAV_SIM_SOURCES})
  target_link_libraries(ptinav_sim PUBLIC ptinav_core)
  target_compile_options(ptinav_sim PRIVATE -Wall -Wextra -Wpedantic)
endif()

# --- Python extension ptinav._core ----------------------------------------------
if(PTINAV_BUILD_PYTHON)
  find_package(pybind11 CONFIG REQUIRED)
  file(GLOB PTINAV_BINDING_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cpp/bindings/*.cpp)
  pybind11_add_module(_core ${PTINAV_BINDING_SOURCES})
  target_link_libraries(_core PRIVATE ptinav_core)
  if(TARGET ptinav_sim)
    target_link_libraries(_core PRIVATE ptinav_sim)
  endif()
  target_compile_definitions(_core PRIVATE PTINAV_VERSION="${PROJECT_VERSION}")
  target_compile_options(_core PRIVATE -Wall -Wextra)
  install(TARGETS _core DESTINATION ptinav)
endif()

# --- GoogleTest: one executable per component -----------------------------------
if(PTINAV_BUILD_TESTS)
  enable_testing()
  find_package(GTest CONFIG REQUIRED)
  include(GoogleTest)
  file(GLOB PTINAV_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/tests/cpp/test_*.cpp)
  foreach(test_source ${PTINAV_TEST_SOURCES})
    get_filename_component(test_name ${test_source} NAME_WE)
    add_executable(${test_name} ${test_source})
    target_link_libraries(${test_name} PRIVATE ptinav_core GTest::gtest_main)
    if(TARGET ptinav_sim)
      target_link_libraries(${test_name} PRIVATE ptinav_sim)
    endif()
    target_compile_options(${test_name} PRIVATE -Wall -Wextra)
    gtest_discover_tests(${test_name} DISCOVERY_TIMEOUT 60)
  endforeach()
endif()

# --- Google Benchmark: the navigation cycle's stages (docs/development.md, "Benchmarks") --
# Benchmarks are not tests: ctest does not run them and nothing asserts a time.
if(PTINAV_BUILD_BENCHMARKS)
  find_package(benchmark CONFIG QUIET)
  if(NOT benchmark_FOUND)
    message(FATAL_ERROR
      "PTINAV_BUILD_BENCHMARKS=ON needs Google Benchmark: install the Debian package "
      "libbenchmark-dev (sudo apt-get install libbenchmark-dev), or set benchmark_DIR")
  endif()
  file(GLOB PTINAV_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench/bench_*.cpp)
  foreach(bench_source ${PTINAV_BENCH_SOURCES})
    get_filename_component(bench_name ${bench_source} NAME_WE)
    add_executable(${bench_name} ${bench_source})
    target_link_libraries(${bench_name} PRIVATE ptinav_core benchmark::benchmark)
    target_compile_options(${bench_name} PRIVATE -Wall -Wextra)
  endforeach()
endif()
