#!/usr/bin/env bash
# Create the virtual environment if it is missing and install the pinned
# dependencies into it, then point the ROS wheels' CMake files at this
# machine's Python (see fix_cmake_paths.sh).
#
# Running it on an existing environment installs what changed; it does not
# remove packages that were dropped from requirements.txt (make clean does).
#
# Usage: scripts/install_deps.sh PYTHON VENV REQUIREMENTS CONSTRAINTS
set -euo pipefail

usage="usage: $0 PYTHON VENV REQUIREMENTS CONSTRAINTS"
python=${1:?$usage}
venv=${2:?$usage}
requirements=${3:?$usage}
constraints=${4:?$usage}

# What pip cannot install: the interpreter, and the C/C++ tool chain and
# CMake that build the interface packages (Debian: apt install cmake g++).
missing=()
for tool in "$python" cmake cc c++; do
    command -v "$tool" > /dev/null || missing+=("$tool")
done
if (( ${#missing[@]} )); then
    echo "install_deps: not found on PATH: ${missing[*]} (Debian 12: apt install python3.11-venv cmake g++)" >&2
    exit 1
fi

# A missing environment, or one whose creation was cut short (no pip yet): made anew.
if [[ ! -x $venv/bin/python ]] || ! "$venv/bin/python" -m pip --version > /dev/null 2>&1; then
    "$python" -m venv --clear "$venv"
fi
"$venv/bin/python" -m pip install --quiet --upgrade -c "$constraints" pip
"$venv/bin/python" -m pip install --quiet -c "$constraints" -r "$requirements"
"$(dirname "$0")/fix_cmake_paths.sh" "$venv"
