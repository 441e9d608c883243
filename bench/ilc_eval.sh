#!/bin/sh
# The ILC evaluation of the offline solver (issue 6): per floor, a map from
# 4 of every 5 traces (sorted by name; all their waypoints anchored), then
# each 5th trace refined against it with only its first waypoint anchored,
# scored at its other waypoints beside PDR alone.
# Usage: ilc_eval.sh BUILD_DIR [refine flags...]   (needs ../shared/data/ilc)
# FLOOR_PLAN=1 ilc_eval.sh ...: both build-map and refine get the floor's plan
# (--floor-plan ../shared/data/ilc/site2/FLOOR).
set -eu
ILOC="$1/bin/iloc"
shift
WORK=${TMPDIR:-/tmp}/iloc_ilc_eval
rm -rf "$WORK"
mkdir -p "$WORK/sessions"
"$ILOC" import --format ilc --input ../shared/data/ilc --out "$WORK/sessions" --quiet > /dev/null
i=0
for f in "$WORK"/sessions/*.session.jsonl; do
  floor=$(head -1 "$f" | sed 's/.*"floor":"\([^"]*\)".*/\1/')
  i=$((i + 1))
  set_name=map
  [ $((i % 5)) -eq 0 ] && set_name=test
  mkdir -p "$WORK/$floor/$set_name"
  ln -s "$f" "$WORK/$floor/$set_name/"
done
field() { sed -n "s/^  \"$1\": \([-0-9.e]*\),*$/\1/p" "$2" | head -1; }
for floor_dir in "$WORK"/*/; do
  floor=$(basename "$floor_dir")
  [ -d "$floor_dir/map" ] || continue
  PLAN=""
  [ "${FLOOR_PLAN:-0}" = 1 ] && PLAN="--floor-plan ../shared/data/ilc/site2/$floor"
  # shellcheck disable=SC2086
  "$ILOC" build-map --input "$floor_dir/map" --out "$floor_dir/m" --quiet --json $PLAN > "$floor_dir/map.json.out"
  echo "$floor map: $(field aps "$floor_dir/map.json.out") APs, $(field residuals "$floor_dir/map.json.out") residuals, $(field solve_seconds "$floor_dir/map.json.out") s"
  for t in "$floor_dir"/test/*.session.jsonl; do
    # shellcheck disable=SC2086
    "$ILOC" refine --input "$t" --map "$floor_dir/m/map.json" --out "$floor_dir/r.csv" --quiet --json $PLAN "$@" \
      > "$floor_dir/r.json" || true
    # The multi-user EKF seeded by the map (issue 5's filter), same marks.
    "$ILOC" track --method multi-user-ekf --format session --input "$t" \
      --map "$floor_dir/m/ekf_seed.json" > "$floor_dir/t.json" 2> /dev/null || true
    echo "$floor $(basename "$t" .session.jsonl) marks $(field marks_scored "$floor_dir/r.json") refined $(field mark_error_mean_m "$floor_dir/r.json") pdr $(field dr_mark_error_mean_m "$floor_dir/r.json") usable $(grep -c '"usable": true' "$floor_dir/r.json") ekf $(field mark_error_mean_m "$floor_dir/t.json")"
  done
done | awk '{print} $3=="marks" {n+=$4; r+=$4*$6; p+=$4*$8; e+=$4*$12} END {printf "all: %d waypoints, refined %.2f m, PDR %.2f m, multi-user EKF seeded by the map %.2f m (mean per waypoint)\n", n, r/n, p/n, e/n}'
