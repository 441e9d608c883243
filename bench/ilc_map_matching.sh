#!/bin/sh
# Map matching on the ILC floors (issue 6), five-fold: per floor, the traces
# (sorted by name) in five folds; each fold's traces are refined against a
# map built from the other four (their waypoints anchored), with only their
# first waypoint anchored and, with FLOOR_PLAN=1 (the default), the floor's
# plan (--floor-plan); scored at their other waypoints beside PDR alone.
# Pass --rssi-sigma-db 1000 to weigh the WiFi out; MAP_FLAGS='...' go to
# build-map.
# Usage: [FLOOR_PLAN=0] [MAP_FLAGS=...] ilc_map_matching.sh BUILD_DIR [refine flags...]
#        (needs ../shared/data/ilc)
set -eu
. "$(dirname "$0")/ilc_folds.sh"
ILOC="$1/bin/iloc"
shift
WORK=${TMPDIR:-/tmp}/iloc_ilc_map_matching
rm -rf "$WORK"
mkdir -p "$WORK"
for floor in F3 F4; do
  SRC=../shared/data/ilc/site2/$floor
  PLAN=""
  [ "${FLOOR_PLAN:-1}" = 1 ] && PLAN="--floor-plan $SRC"
  for k in 0 1 2 3 4; do
    ilc_fold_inputs "$SRC" $k "$WORK/$floor-$k/in"
    # shellcheck disable=SC2086
    "$ILOC" build-map --format ilc --input "$WORK/$floor-$k/in" --out "$WORK/$floor-$k/m" --quiet \
      --json $PLAN ${MAP_FLAGS:-} > /dev/null
    i=0
    for t in "$SRC"/path_data_files/*.txt; do
      if [ $((i % 5)) -eq $k ]; then
        # shellcheck disable=SC2086
        "$ILOC" refine --format ilc --input "$t" --map "$WORK/$floor-$k/m/map.json" $PLAN \
          --out "$WORK/r.csv" --quiet --json "$@" > "$WORK/r.json" 2> /dev/null || true
        python3 - "$WORK/r.json" <<'PY'
import json, sys
try:
    r = json.load(open(sys.argv[1]))
    print(r['marks_scored'], r['mark_error_mean_m'], r['dr_mark_error_mean_m'], int(r['usable']))
except Exception:
    print(0, 0, 0, 0)
PY
      fi
      i=$((i + 1))
    done
  done
done | awk '{n+=$1; r+=$1*$2; p+=$1*$3; u+=$4; c++}
  END {printf "%d traces (%d usable), %d waypoints: refined %.2f m, PDR %.2f m (mean per waypoint)\n", c, u, n, r/n, p/n}'
