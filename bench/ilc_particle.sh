#!/bin/sh
# Map matching by particles on the ILC floors (issue 6): every trace of
# site2 F3 and F4 tracked with `iloc track --method particle` from its first
# waypoint over the floor's plan (no WiFi), scored at its other waypoints
# beside dead reckoning, per floor.
# Usage: ilc_particle.sh BUILD_DIR [track flags...]   (needs ../shared/data/ilc)
set -eu
ILOC="$1/bin/iloc"
shift
WORK=${TMPDIR:-/tmp}/iloc_ilc_particle
rm -rf "$WORK"
mkdir -p "$WORK"
"$ILOC" import --format ilc --input ../shared/data/ilc --out "$WORK" --quiet > /dev/null
for f in "$WORK"/*.session.jsonl; do
  floor=$(head -1 "$f" | sed 's/.*"floor":"\([^"]*\)".*/\1/')
  for m in dr particle; do
    "$ILOC" track --method $m --format session --input "$f" \
      --floor-plan "../shared/data/ilc/site2/$floor" "$@" > "$WORK/t.json" 2> /dev/null || true
    python3 - "$WORK/t.json" "$floor" "$m" <<'PY'
import json, sys
try:
    r = json.load(open(sys.argv[1]))
    print(sys.argv[2], sys.argv[3], len(r['mark_errors_m']), r['mark_error_mean_m'], r['seconds'])
except Exception:
    print(sys.argv[2], sys.argv[3], 0, 0, 0)
PY
  done
done | awk '{k=$1" "$2; n[k]+=$3; s[k]+=$3*$4; t[k]+=$5; a[$2]+=$3; b[$2]+=$3*$4}
  END {for (k in n) printf "%s: %d waypoints, %.2f m mean, %.2f s\n", k, n[k], s[k]/n[k], t[k];
       for (m in a) printf "all %s: %d waypoints, %.2f m mean\n", m, a[m], b[m]/a[m]}' | sort
