#!/bin/sh
# Runs every benchmark of a build tree. Usage: run.sh BUILD_DIR
set -eu
for b in "$1"/bin/*_bench; do
  echo "== $b"
  "$b" --benchmark_min_time=1
done
