#!/usr/bin/env bash
# ptinav's one test command (README): installs what a fresh Debian machine lacks, builds
# the project with its tests, runs ctest and pytest, and fails if either fails.
#
#   PTINAV_VENV   virtual environment to use or create   (default: .venv)
#   PTINAV_JOBS   parallel build jobs                     (default: nproc)
set -euo pipefail
cd "$(dirname "$0")/.."

# Debian packages: the compiler and the C++ libraries found by CMake, and the runtime
# libraries Open3D needs to render without a display.
debs=(g++ libeigen3-dev libgtest-dev libusb-1.0-0 libegl1 libegl-mesa0 libgl1-mesa-dri)
missing=()
for p in "${debs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  if [[ $(id -u) -eq 0 ]] && command -v apt-get >/dev/null; then
    echo "== installing Debian packages: ${missing[*]}"
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}"
  else
    echo "ptinav tests need these Debian packages: ${missing[*]}" >&2
    echo "install them with: sudo apt-get install ${missing[*]}" >&2
    exit 1
  fi
fi

venv=${PTINAV_VENV:-.venv}
jobs=${PTINAV_JOBS:-$(nproc)}
if [[ ! -x "$venv/bin/python" ]]; then
  echo "== creating virtual environment $venv"
  python3 -m venv "$venv"
fi
py="$venv/bin/python"
"$py" -m pip install -q --upgrade pip
"$py" -m pip install -q cmake ninja pybind11

echo "== C++ tests (GoogleTest via ctest)"
"$venv/bin/cmake" -S . -B build/tests -G Ninja -DCMAKE_BUILD_TYPE=Release \
  -DPTINAV_BUILD_TESTS=ON -DPTINAV_BUILD_PYTHON=OFF -DPython_EXECUTABLE="$py" >/dev/null
"$venv/bin/cmake" --build build/tests -j "$jobs"
"$venv/bin/ctest" --test-dir build/tests --output-on-failure -j "$jobs"

echo "== Python package (pip install .[test,viz,ros])"
CMAKE_BUILD_PARALLEL_LEVEL=$jobs "$py" -m pip install -q ".[test,viz,ros]"

echo "== Python tests (pytest)"
# Exit status 5 (no test collected) counts as a failure: the suite must run.
# PTINAV_TEST_ROS=1: the ROS 2 tests fail, not skip, without the ros extra. Their nodes
# find each other on this host only (tests/python/conftest.py sets the discovery range
# and a domain per test).
PTINAV_TEST_ROS=1 ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ROS_LOCALHOST_ONLY=1 "$py" -m pytest -q tests/python
