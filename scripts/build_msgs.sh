#!/usr/bin/env bash
# Build the fes_sim_msgs interface package (msg_defs/) and install it into
# the virtual environment, where the ROS wheels' ament prefix already is.
#
# The build starts from an empty build directory each time, so a renamed or
# removed .msg file leaves no generated code behind in build/.
#
# Usage: scripts/build_msgs.sh VENV SOURCE_DIR BUILD_DIR
set -euo pipefail

venv=$(realpath "${1:?usage: $0 VENV SOURCE_DIR BUILD_DIR}")
source_dir=$(realpath "${2:?usage: $0 VENV SOURCE_DIR BUILD_DIR}")
build_dir=${3:?usage: $0 VENV SOURCE_DIR BUILD_DIR}

# ament_cmake finds its packages through the ament index at configure time.
export AMENT_PREFIX_PATH=$venv
export PATH=$venv/bin:$PATH
# A sub-build of its own: no "Entering directory" chatter from the outer make.
unset MAKEFLAGS MFLAGS MAKELEVEL

rm -rf "$build_dir"
cmake -S "$source_dir" -B "$build_dir" --log-level=WARNING \
    -DCMAKE_BUILD_TYPE=Release \
    -DCMAKE_INSTALL_PREFIX="$venv" \
    -DCMAKE_PREFIX_PATH="$venv" \
    -DPython3_EXECUTABLE="$venv/bin/python" \
    -DPYTHON_EXECUTABLE="$venv/bin/python" \
    -DBUILD_TESTING=OFF
cmake --build "$build_dir" --parallel "$(nproc)"
# The list of installed files goes to a log; errors still reach stderr.
cmake --install "$build_dir" > "$build_dir/install.log"
echo "build_msgs: installed $(basename "$source_dir") into $venv (file list: $build_dir/install.log)"
