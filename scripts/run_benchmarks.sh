#!/usr/bin/env bash
# Run every bench/*.py script in the project environment, one after another.
# Benchmarks print their own ratios; a failing one stops the run.
#
# Usage: scripts/run_benchmarks.sh
set -euo pipefail

repo=$(cd "$(dirname "$0")/.." && pwd)
cd "$repo"
source scripts/env.sh

shopt -s nullglob
benchmarks=(bench/*.py)
if (( ${#benchmarks[@]} == 0 )); then
    echo 'run_benchmarks: no bench/*.py scripts'
    exit 0
fi
for benchmark in "${benchmarks[@]}"; do
    echo "== $benchmark"
    python "$benchmark"
done
