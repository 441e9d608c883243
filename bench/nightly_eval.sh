#!/bin/sh
# Nightly change detection on the simulated venue (issue 7): night 1 as
# simulated, night 2 with 5 APs moved by 8 m and 3 removed; build-map on
# night 1, then on night 2 with night 1's map as the prior; changes.json is
# scored against the truth of both nights.
# Usage: bench/nightly_eval.sh BUILD_DIR [SEED...]   (default seeds 1-6)
# Extra build-map flags for night 2 in $EXTRA, e.g. EXTRA="--release-moved off".
set -eu
ILOC="$1/bin/iloc"
shift
SEEDS=${*:-1 2 3 4 5 6}
W=${TMPDIR:-/tmp}/iloc_nightly_eval
for seed in $SEEDS; do
  D=$W/seed$seed
  rm -rf "$D"
  mkdir -p "$D"
  "$ILOC" simulate --scenario venue --seed "$seed" --out "$D/n1" --quiet > /dev/null
  "$ILOC" simulate --scenario venue --seed "$seed" --moved-aps 5 --move-m 8 --removed-aps 3 \
    --out "$D/n2" --quiet > /dev/null
  "$ILOC" build-map --input "$D/n1" --out "$D/m1" --quiet > /dev/null
  # shellcheck disable=SC2086
  "$ILOC" build-map --input "$D/n2" --prior-map "$D/m1/map.json" --out "$D/m2" --quiet \
    ${EXTRA:-} > /dev/null
  python3 - "$D" "$seed" <<'PY'
import json, math, sys
D, seed = sys.argv[1:3]
c = json.load(open(f'{D}/m2/changes.json'))
a1 = {a['bssid']: (a['x_m'], a['y_m']) for a in json.load(open(f'{D}/n1/truth.json'))['aps']}
a2 = {a['bssid']: (a['x_m'], a['y_m']) for a in json.load(open(f'{D}/n2/truth.json'))['aps']}
moved = {b: math.dist(a1[b], a2[b]) for b in a1 if b in a2 and math.dist(a1[b], a2[b]) > 0.01}
flagged = {m['id'] for m in c['moved']}
big = [b for b in moved if moved[b] >= 5]
false = [b for b in flagged if b not in moved]
gone = [b for b in a1 if b not in a2]
print(f'seed {seed}: moved >= 5 m flagged {sum(b in flagged for b in big)}/{len(big)}, '
      f'unmoved flagged {len(false)}, removed found {sum(r["id"] in gone for r in c["removed"])}/{len(gone)}, '
      f'added {len(c["added"])}')
PY
done
