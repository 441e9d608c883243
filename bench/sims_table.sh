#!/bin/sh
# The offline solver beside the filters on simulated scenarios (issues 5, 6):
# per case, mark error mean / aligned trajectory RMSE / AP error mean (m).
# Each session is anchored only at its first mark; the others are scored.
# Filters: the mean over sessions of each session's figures.
# Usage: [SEEDS="4 5 6"] bench/sims_table.sh BUILD_DIR   (seeds 1 2 3 by default;
#        writes under $TMPDIR or /tmp)
set -eu
ILOC="$1/bin/iloc"
W=${TMPDIR:-/tmp}/iloc_sims_table
rm -rf "$W"
mkdir -p "$W"
row() {  # row NAME DIR : the five columns of one case
  D=$2
  for m in dr ekf-slam multi-user-ekf; do
    "$ILOC" track --method $m --format session --input "$D" --truth "$D/truth.json" --json > "$D.$m.json"
  done
  "$ILOC" build-map --input "$D" --truth "$D/truth.json" --anchors first --out "$D.map" --quiet --json > "$D.off.json" || true
  "$ILOC" build-map --input "$D" --truth "$D/truth.json" --anchors first --path-loss fixed \
    --device-offset-sigma-db 1 --out "$D.map2" --quiet --json > "$D.fix.json" 2> /dev/null || true
  python3 - "$1" "$D" <<'PY'
import json, sys
name, D = sys.argv[1:3]
def filt(path):
    j = json.load(open(path))
    rows = j.get('per_session', [j])
    def mean(k):
        v = [r[k] for r in rows if r.get(k) is not None]
        return '%.2f' % (sum(v) / len(v)) if v else '-'
    return '%s / %s / %s' % (mean('mark_error_mean_m'), mean('trajectory_rmse_aligned_m'), mean('landmark_error_mean_m'))
def off(path):
    j = json.load(open(path))
    s = '%.2f / %.2f / %.2f' % (j['mark_error_mean_m'], j['trajectory_rmse_aligned_m'], j['ap_error_mean_m'])
    return s if j['usable'] else s + ' (not usable)'
cols = [filt(f'{D}.{m}.json') for m in ('dr', 'ekf-slam', 'multi-user-ekf')]
cols += [off(f'{D}.off.json'), off(f'{D}.fix.json')]
print(f'| {name} | ' + ' | '.join(cols) + ' |')
PY
}
echo "| case | DR | EKF SLAM | multi-user EKF | offline, defaults | offline, the EKF's model |"
echo "| --- | --- | --- | --- | --- | --- |"
for sc in thesis-sim venue; do
  for seed in ${SEEDS:-1 2 3}; do
    "$ILOC" simulate --scenario $sc --seed $seed --out "$W/$sc-$seed" --quiet > /dev/null
    row "$sc $seed" "$W/$sc-$seed"
  done
done
cp -r "$(dirname "$0")/../data/corridor" "$W/corridor"
row "corridor (data/)" "$W/corridor"
