#!/usr/bin/env bash
# Install fes_sim into the virtual environment: an editable install, so code
# edits apply without reinstalling, plus the ament layout `ros2 run` and the
# ament index expect (see link_ament_layout.py).
#
# Usage: scripts/install_fes_sim.sh VENV
set -euo pipefail

venv=${1:?usage: $0 VENV}
repo=$(cd "$(dirname "$0")/.." && pwd)

# No build isolation: build with the pinned setuptools already in the venv
# instead of fetching the newest one for every install. The warning silenced
# is setuptools' notice that ./fes_sim shadows the install when Python runs
# from the repository root, which is what an editable install means here.
PYTHONWARNINGS='ignore:Editable installation' \
    "$venv/bin/python" -m pip install --quiet --no-deps --no-build-isolation --editable "$repo"
"$venv/bin/python" "$repo/scripts/link_ament_layout.py"
