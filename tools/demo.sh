#!/bin/sh
# make demo: the main job on the bundled sample (data/), then, when the
# shared recordings are beside the project, an import of the real ILC traces.
# Usage: demo.sh ILOC DATA_DIR OUT_DIR
set -eu
ILOC=$1
DATA=$2
OUT=$3
rm -rf "$OUT"
mkdir -p "$OUT"

echo "== 1. validate the bundled sessions ($DATA/)"
"$ILOC" validate --input "$DATA/corridor" "$DATA/attic"

echo
echo "== 2. summary of the bundled sessions"
"$ILOC" info --input "$DATA/corridor" "$DATA/attic"

echo
echo "== 3. the simulator remakes the sample bit for bit (data/README.md)"
sh "$DATA/make_data.sh" "$ILOC" "$OUT/sim" > /dev/null
for f in $(cd "$DATA" && ls corridor/* attic/*); do
  cmp -s "$DATA/$f" "$OUT/sim/$f" || { echo "differs: $f"; exit 1; }
done
echo "identical: $(cd "$DATA" && ls corridor/* attic/* | wc -l) files"

echo
echo "== 4. build a map from the corridor walks (the offline solver), then refine"
echo "      walker 3 against the map of walkers 1 and 2 with only its first mark"
mkdir -p "$OUT/map"
"$ILOC" build-map --input "$DATA/corridor" --truth "$DATA/corridor/truth.json" \
  --out "$OUT/map" --quiet --json > "$OUT/map/summary.json"
grep -E '"(sessions|aps|residuals|solve_seconds|trajectory_rmse_aligned_m|ap_error_mean_m|usable)"' \
  "$OUT/map/summary.json"
"$ILOC" build-map --input "$DATA/corridor/corridor-walker-1.session.jsonl" \
  "$DATA/corridor/corridor-walker-2.session.jsonl" --out "$OUT/map12" --quiet --json > /dev/null
"$ILOC" refine --input "$DATA/corridor/corridor-walker-3.session.jsonl" \
  --map "$OUT/map12/map.json" --out "$OUT/walker-3.csv" --quiet --json > "$OUT/refine.json"
grep -E '"(mark_error_mean_m|dr_mark_error_mean_m)"' "$OUT/refine.json" | head -2

ILC=../shared/data/ilc
if [ -d "$ILC" ]; then
  echo
  echo "== 5. import the shared ILC recordings ($ILC)"
  "$ILOC" import --format ilc --input "$ILC" --out "$OUT/ilc"
fi

echo
echo "outputs:"
echo "  $OUT/sim/   sessions and truth remade by iloc simulate"
echo "  $OUT/map/   map.json, ekf_seed.json, radio_map.json, trajectories/, report.html (iloc build-map; open it in a browser)"
echo "  $OUT/walker-3.csv   walker 3 refined against the map of walkers 1 and 2"
[ -d "$OUT/ilc" ] && echo "  $OUT/ilc/   one iloc.session/1 file per ILC trace"
exit 0
