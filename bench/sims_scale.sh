#!/bin/sh
# The scale and the shape of thesis-sim walks (issues 15, 19): dead reckoning,
# EKF SLAM and the offline solver, each session anchored at its first mark
# only. Per method over the seeds: the mean mark error, the trajectory RMSE
# after a similarity alignment (the shape: scale, rotation and shift taken
# out), the similarity scale (the factor the walk must be stretched by to fit
# the truth: 1 is the true scale), how often each is the best, and the
# correlation between the scale DR needs and the correction each method
# applied (DR's similarity scale over the method's): near 0 when a method's
# scale moves do not follow what the walk needs (high when they do, or when
# it moves every walk by one factor: read it with the scale column).
# Usage: [SEEDS="10 11 ..."] bench/sims_scale.sh BUILD_DIR
#        (seeds 10-49 by default: no table or default of the project used
#        them; writes under $TMPDIR or /tmp)
set -eu
ILOC="$1/bin/iloc"
W=${TMPDIR:-/tmp}/iloc_sims_scale
rm -rf "$W"
mkdir -p "$W"
for seed in ${SEEDS:-$(seq 10 49)}; do
  D=$W/thesis-sim-$seed
  "$ILOC" simulate --scenario thesis-sim --seed "$seed" --out "$D" --quiet > /dev/null
  for m in dr ekf-slam; do
    "$ILOC" track --method $m --format session --input "$D" --truth "$D/truth.json" --json \
      --quiet > "$D.$m.json"
  done
  "$ILOC" build-map --input "$D" --truth "$D/truth.json" --anchors first --out "$D.map" \
    --quiet --json > "$D.off.json" || true
  rm -rf "$D.map"
done
python3 - "$W" ${SEEDS:-$(seq 10 49)} <<'PY'
import json, statistics as st, sys
W, seeds = sys.argv[1], sys.argv[2:]
names = ('DR', 'EKF SLAM', 'offline')
rows = []
for s in seeds:
    D = f'{W}/thesis-sim-{s}'
    r = [json.load(open(f'{D}.{m}.json'))['per_session'][0] for m in ('dr', 'ekf-slam')]
    try:
        off = json.load(open(f'{D}.off.json'))
    except (OSError, ValueError):
        off = {'error': 'no JSON report'}
    if not off.get('usable'):
        why = off.get('message') or off.get('error') or ''
        print(f'seed {s}: the offline solve is not usable ({why[:80]}): left out')
        continue
    r.append(off)
    rows.append([(x['mark_error_mean_m'], x['trajectory_rmse_similarity_m'], x['similarity_scale'])
                 for x in r])
if not rows:
    sys.exit('no seed with a usable offline solve: nothing to tabulate')
print(f'thesis-sim, {len(rows)} seeds ({seeds[0]}-{seeds[-1]}), anchored at the first mark')
print('| method | mark error mean m | best on marks | similarity RMSE mean m | best in shape |'
      ' similarity scale mean (sd) | corr(needed, applied) |')
print('| --- | --- | --- | --- | --- | --- | --- |')
needed = [r[0][2] for r in rows]
for i, n in enumerate(names):
    mark = st.fmean(r[i][0] for r in rows)
    shape = st.fmean(r[i][1] for r in rows)
    best_mark = sum(min(range(3), key=lambda j: r[j][0]) == i for r in rows)
    best_shape = sum(min(range(3), key=lambda j: r[j][1]) == i for r in rows)
    scale = [r[i][2] for r in rows]
    applied = [r[0][2] / r[i][2] for r in rows]
    corr = st.correlation(needed, applied) if i > 0 and len(rows) > 2 else float('nan')
    print(f'| {n} | {mark:.3f} | {best_mark} | {shape:.3f} | {best_shape} |'
          f' {st.fmean(scale):.3f} ({st.stdev(scale) if len(scale) > 1 else 0:.3f}) |'
          f' {"-" if i == 0 else f"{corr:.2f}"} |')
for i, n in ((1, 'EKF SLAM'), (2, 'offline')):
    print(f'{n}: mark error above DR\'s on {sum(r[i][0] > r[0][0] for r in rows)} of {len(rows)},'
          f' shape worse than DR\'s on {sum(r[i][1] > r[0][1] for r in rows)}')
PY
