#!/usr/bin/env bash
# Run one set-up step quietly: its output goes to build/setup/NAME.log and
# the terminal gets one line with the time it took. On failure the last
# lines of the log are shown, with the log's path.
#
# Usage: scripts/step.sh NAME DESCRIPTION COMMAND [ARGS...]
set -euo pipefail

name=${1:?usage: $0 NAME DESCRIPTION COMMAND [ARGS...]}
description=${2:?usage: $0 NAME DESCRIPTION COMMAND [ARGS...]}
shift 2
log_dir=build/setup
mkdir -p "$log_dir"
log=$log_dir/$name.log

start=$(date +%s%N)
if "$@" > "$log" 2>&1; then
    tenths=$((($(date +%s%N) - start) / 100000000))
    printf 'setup: %-46s %4d.%d s  (log: %s)\n' "$description" $((tenths / 10)) $((tenths % 10)) "$log"
else
    code=$?
    echo "setup: $description FAILED (exit $code); the last lines of $log:" >&2
    tail -n 30 "$log" | grep -v "^WARNING: Location '.*' is ignored" >&2 || true
    exit "$code"
fi
