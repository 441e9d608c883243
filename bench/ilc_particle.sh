#!/bin/sh
# Map matching by particles on the ILC floors (issue 6): every trace of
# site2 F3 and F4 tracked with `iloc track --method particle` from its first
# waypoint over the floor's plan, scored at its other waypoints beside dead
# reckoning, per floor. WIFI=1: the WiFi against the map weighs the
# particles too, five-fold as in ilc_map_matching.sh: per floor the traces (sorted by
# name) in five folds, each fold tracked against a map built from the other
# four (their waypoints anchored; MAP_FLAGS='...' go to build-map).
# Usage: [WIFI=1] [MAP_FLAGS=...] ilc_particle.sh BUILD_DIR [track flags...]
#        (needs ../shared/data/ilc)
set -eu
. "$(dirname "$0")/ilc_folds.sh"
ILOC="$1/bin/iloc"
shift
WORK=${TMPDIR:-/tmp}/iloc_ilc_particle
rm -rf "$WORK"
mkdir -p "$WORK/s"
"$ILOC" import --format ilc --input ../shared/data/ilc --out "$WORK/s" --quiet > /dev/null
for floor in F3 F4; do
  SRC=../shared/data/ilc/site2/$floor
  if [ "${WIFI:-0}" = 1 ]; then
    for k in 0 1 2 3 4; do
      ilc_fold_inputs "$SRC" $k "$WORK/$floor-$k/in"
      # shellcheck disable=SC2086
      "$ILOC" build-map --format ilc --input "$WORK/$floor-$k/in" --out "$WORK/$floor-$k/m" \
        --quiet --json --floor-plan "$SRC" ${MAP_FLAGS:-} > /dev/null
    done
  fi
  i=0
  for t in "$SRC"/path_data_files/*.txt; do
    f="$WORK/s/$(basename "$t" .txt).session.jsonl"
    MAP=""
    [ "${WIFI:-0}" = 1 ] && MAP="--map $WORK/$floor-$((i % 5))/m/map.json"
    i=$((i + 1))
    for m in dr particle; do
      # shellcheck disable=SC2086
      "$ILOC" track --method $m --format session --input "$f" --floor-plan "$SRC" $MAP "$@" \
        > "$WORK/t.json" 2> /dev/null || true
      python3 - "$WORK/t.json" "$floor" "$m" <<'PY'
import json, sys
try:
    r = json.load(open(sys.argv[1]))
    print(sys.argv[2], sys.argv[3], len(r['mark_errors_m']), r['mark_error_mean_m'], r['seconds'])
except Exception:
    print(sys.argv[2], sys.argv[3], 0, 0, 0)
PY
    done
  done
done | awk '{k=$1" "$2; n[k]+=$3; s[k]+=$3*$4; t[k]+=$5; a[$2]+=$3; b[$2]+=$3*$4; z[k]+=($3==0)}
  END {for (k in n) printf "%s: %d waypoints, %.2f m mean, %.2f s, %d traces failed\n", k, n[k], s[k]/n[k], t[k], z[k];
       for (m in a) printf "all %s: %d waypoints, %.2f m mean\n", m, a[m], b[m]/a[m]}' | sort
