#!/bin/sh
# Nightly change detection on the simulated venue (issues 7, 20). Per seed:
# night 0 as simulated; night 1 (its own walkers, routes and noise over the
# same building, APs and shadowing) with 5 APs moved by 8 m, 3 removed and 3
# added; and night 1 again with nothing changed. build-map on night 0, then
# on each night 1 with night 0's map as the prior. changes.json is scored
# against the truth: per kind (moved, removed, added) what was listed and
# what was confirmed, against what changed; the unchanged night should list
# nothing confirmed.
# Usage: bench/nightly_eval.sh BUILD_DIR [SEED...]   (default seeds 1-6)
# Extra build-map flags for night 1 in $EXTRA, e.g. EXTRA="--release-moved off";
# $BUILD_ILOC: another iloc for the build-map steps (e.g. an older one, to
# compare on the same nights).
set -eu
ILOC="$1/bin/iloc"
BUILD=${BUILD_ILOC:-$ILOC}
shift
SEEDS=${*:-1 2 3 4 5 6}
W=${TMPDIR:-/tmp}/iloc_nightly_eval
for seed in $SEEDS; do
  D=$W/seed$seed
  rm -rf "$D"
  mkdir -p "$D"
  "$ILOC" simulate --scenario venue --seed "$seed" --out "$D/n0" --quiet > /dev/null
  "$ILOC" simulate --scenario venue --seed "$seed" --night 1 --moved-aps 5 --move-m 8 \
    --removed-aps 3 --added-aps 3 --out "$D/n1" --quiet > /dev/null
  "$ILOC" simulate --scenario venue --seed "$seed" --night 1 --out "$D/n1same" --quiet > /dev/null
  "$BUILD" build-map --input "$D/n0" --out "$D/m0" --quiet > /dev/null
  for n in n1 n1same; do
    # shellcheck disable=SC2086
    "$BUILD" build-map --input "$D/$n" --prior-map "$D/m0/map.json" --out "$D/m_$n" --quiet \
      ${EXTRA:-} > /dev/null
  done
  python3 - "$D" "$seed" <<'PY'
import json, math, sys
D, seed = sys.argv[1:3]
def truth(n):
    return {a['bssid']: (a['x_m'], a['y_m']) for a in json.load(open(f'{D}/{n}/truth.json'))['aps']}
t0 = truth('n0')
for n in ('n1', 'n1same'):
    t1 = truth(n)
    c = json.load(open(f'{D}/m_{n}/changes.json'))
    true = {'moved': {b for b in t0 if b in t1 and math.dist(t0[b], t1[b]) > 0.01},
            'removed': {b for b in t0 if b not in t1},
            'added': {b for b in t1 if b not in t0}}
    out = []
    for kind in ('moved', 'removed', 'added'):
        listed = {a['id'] for a in c[kind]}
        # Without a verdict (an older changes.json), listed counts as confirmed.
        confirmed = {a['id'] for a in c[kind] if a.get('verdict', 'confirmed') == 'confirmed'}
        out.append(f'{kind} true {len(true[kind])} listed {len(listed)} ({len(listed & true[kind])} right) '
                   f'confirmed {len(confirmed)} ({len(confirmed & true[kind])} right)')
    print(f'seed {seed} {n}: ' + '; '.join(out))
PY
done
