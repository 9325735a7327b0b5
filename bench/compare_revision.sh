#!/usr/bin/env bash
# The C++ benchmarks of another revision and of this tree, in one run,
# alternated (old, new, old, new, ...) so that the VM's load falls on both:
#   bench/compare_revision.sh REV [ROUNDS]     e.g. REV = 856e157 (before the RobotModel redesign)
# Builds REV's benchmark binaries (Release) in a temporary copy of REV (git archive: no
# worktree is added to the repository), then runs
# densort_bench_dynamics, densort_bench_sim and densort_bench_nn of both,
# ROUNDS times each (default 3), then bench/bench_engine.py (the engine's wall
# clock against cyclictest, and setpoint latency) with REV's engine and with
# this tree's, DENSORT_BENCH_SECONDS (default here 30) each. Compare the medians.
set -euo pipefail
cd "$(dirname "$0")/.."
rev=${1:?usage: bench/compare_revision.sh REV [ROUNDS]}
rounds=${2:-3}
tools/setup >/dev/null
old=$(mktemp -d /tmp/densort-rev.XXXXXX)
trap 'rm -rf "$old"' EXIT
git archive "$rev" | tar -x -C "$old"
.venv/bin/cmake -S "$old" -B "$old/build" -G Ninja -DCMAKE_BUILD_TYPE=Release -DDENSORT_BUILD_TESTS=OFF \
  -DDENSORT_BUILD_PYTHON=OFF -DDENSORT_BUILD_BENCH=ON -DPython_EXECUTABLE="$PWD/.venv/bin/python" \
  -DCMAKE_MAKE_PROGRAM="$PWD/.venv/bin/ninja" >/dev/null
.venv/bin/cmake --build "$old/build" -j2 --target densort_bench_dynamics densort_bench_sim densort_bench_nn \
  densort-engine >/dev/null
for b in dynamics sim nn; do
  for r in $(seq "$rounds"); do
    echo "### $b, round $r: $rev"; "$old/build/densort_bench_$b" "$old/python/densort/data"
    echo "### $b, round $r: this tree ($(git rev-parse --short HEAD))"; build/py/densort_bench_$b python/densort/data
  done
done
export DENSORT_BENCH_SECONDS=${DENSORT_BENCH_SECONDS:-30}
echo "### engine: $rev"
DENSORT_ENGINE_BIN="$old/build/densort-engine" DENSORT_ENGINE_CONFIG="$old/python/densort/data/engine/thesis.yaml" \
  tools/netns-run .venv/bin/python bench/bench_engine.py
echo "### engine: this tree ($(git rev-parse --short HEAD))"
tools/netns-run .venv/bin/python bench/bench_engine.py
