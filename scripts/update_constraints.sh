#!/usr/bin/env bash
# Regenerate constraints.txt: install requirements.txt, unconstrained, into a
# fresh temporary virtual environment and pin everything it ends up with.
# Review the diff before committing it.
#
# Usage: scripts/update_constraints.sh [PYTHON]
set -euo pipefail

python=${1:-python3.11}
repo=$(cd "$(dirname "$0")/.." && pwd)
venv=$(mktemp -d)
trap 'rm -rf "$venv"' EXIT

"$python" -m venv "$venv"
"$venv/bin/python" -m pip install --quiet --upgrade pip setuptools
"$venv/bin/python" -m pip install --quiet -r "$repo/requirements.txt"
{
    echo "# Every package of a fresh install of requirements.txt, pinned (pip freeze --all)."
    echo "# Regenerate with scripts/update_constraints.sh; do not edit by hand."
    "$venv/bin/python" -m pip freeze --all
} > "$repo/constraints.txt"
echo "update_constraints: wrote $repo/constraints.txt ($(grep -vc '^#' "$repo/constraints.txt") pins)"
