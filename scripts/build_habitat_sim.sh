#!/usr/bin/env bash
# Build a headless habitat-sim wheel from a source checkout (pip cannot: habitat-sim ships
# through conda only). This is how shared/wheels/habitat_sim-0.3.3-*.whl was built.
#
# Usage: scripts/build_habitat_sim.sh HABITAT_SIM_CHECKOUT OUT_DIR
#   HABITAT_SIM_CHECKOUT  a clone of https://github.com/facebookresearch/habitat-sim with its
#                         submodules (git clone --recurse-submodules, or
#                         git submodule update --init --recursive)
#   OUT_DIR               where the wheel is written (created when absent); the build venv
#                         (OUT_DIR/build-venv) and the CMake build folder (OUT_DIR/build) go there too
#   PYTHON                the interpreter the wheel is for (default python3.11)
#   JOBS                  parallel build jobs (default 2)
#
# What it builds: a Release wheel, headless (EGL rendering, WindowlessEglApplication), without
# Bullet physics (enable_physics must be False), CUDA, audio, GUI viewers or tests, with
# USE_SYSTEM_OPENEXR=ON (leaves OpenEXR out: .exr images do not load), stripped, with the
# habitat_sim, magnum and corrade Python packages only (no lib/, include/, share/, bin/).
# Build options, as passed below:
#   HABITAT_BUILD_GUI_VIEWERS=OFF HABITAT_WITH_BULLET=OFF HABITAT_WITH_CUDA=OFF
#   HABITAT_WITH_AUDIO=OFF HABITAT_BUILD_TEST=OFF
#   -C cmake.build-type=Release -C cmake.define.USE_SYSTEM_OPENEXR=ON
#   -C install.strip=true -C "wheel.exclude=/lib/;/include/;/share/;/bin/"
# About 30 min on 2 cores (748 build steps: assimp, magnum, corrade, magnum-plugins,
# magnum-bindings, recast, zstd and habitat-sim's own esp). Build tools: gcc/g++, cmake, ninja.
#
# At run time the wheel needs glibc >= 2.35, GLIBCXX_3.4.29 and the system's libEGL.so.1 and
# libOpenGL.so.0; on Debian/Ubuntu:
#   apt-get install libegl1 libopengl0 libglvnd0 libegl-mesa0 libgl1-mesa-dri
# Install it with: make install-habitat HABITAT_WHEEL=OUT_DIR/habitat_sim-*.whl
set -euo pipefail

usage="usage: $0 HABITAT_SIM_CHECKOUT OUT_DIR  (a habitat-sim source checkout with submodules, and where the wheel goes)"
die() {
    echo "build_habitat_sim.sh: error: $*" >&2
    exit 2
}

if [[ $# -eq 1 && ( $1 == -h || $1 == --help ) ]]; then
    echo "$usage"
    exit 0
fi
[[ $# -eq 2 ]] || die "expected 2 arguments, got $#; $usage"
src=$1
out=$2
[[ -d $src ]] || die "no such folder: $src (a habitat-sim source checkout)"
[[ -f $src/setup.py || -f $src/pyproject.toml ]] || die "$src is not a habitat-sim checkout (no setup.py or pyproject.toml)"
[[ -f $src/src/deps/magnum/CMakeLists.txt ]] || die "$src has no submodules checked out (git -C $src submodule update --init --recursive)"

python=${PYTHON:-python3.11}
command -v "$python" >/dev/null || die "$python not found (set PYTHON to the interpreter the wheel is for)"

mkdir -p "$out"
src=$(cd "$src" && pwd)
out=$(cd "$out" && pwd)
venv=$out/build-venv

"$python" -m venv "$venv"
"$venv/bin/pip" install -q --upgrade pip
"$venv/bin/pip" install -q "scikit-build-core>=0.10" "pybind11>=2.10"

export HABITAT_BUILD_GUI_VIEWERS=OFF HABITAT_WITH_BULLET=OFF HABITAT_WITH_CUDA=OFF HABITAT_WITH_AUDIO=OFF HABITAT_BUILD_TEST=OFF
export CMAKE_BUILD_PARALLEL_LEVEL=${JOBS:-2}
export PATH=$venv/bin:$PATH

pip wheel "$src" -w "$out" --no-deps --no-build-isolation \
    -C cmake.build-type=Release -C cmake.define.USE_SYSTEM_OPENEXR=ON \
    -C cmake.define.PYTHON_EXECUTABLE="$venv/bin/python" \
    -C build-dir="$out/build" -C install.strip=true -C "wheel.exclude=/lib/;/include/;/share/;/bin/"

echo "built: $(ls "$out"/habitat_sim-*.whl)"
