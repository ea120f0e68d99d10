#!/usr/bin/env bash
# Run every benchmark (bench/run_all.py) in the project environment: each
# script's own output, then one table; every figure and the machine go to
# out/bench.json. Arguments go to bench/run_all.py (e.g. --quick).
#
# Usage: scripts/run_benchmarks.sh [--quick] [--only bench_cosim ...]
set -euo pipefail

repo=$(cd "$(dirname "$0")/.." && pwd)
cd "$repo"
source scripts/env.sh

python bench/run_all.py "$@"
