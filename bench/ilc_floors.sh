#!/bin/sh
# Every method on the ILC floors given, five-fold and held out (issue 6): per
# floor the traces (sorted by name) in five folds (ilc_folds.sh); for each
# fold two maps of the other four folds (build-map defaults: all waypoints
# anchored; one without, one with the floor's plan). Each held-out trace
# starts from its first waypoint only and is scored at its other waypoints:
#   pdr              track --method dr (the filters' dead reckoning, no plan)
#   refine           refine against the map without the plan
#   refine+plan      refine --floor-plan against the map built with the plan
#   particle+plan    track --method particle --floor-plan
#   particle+map     the same with --map (the plan map)
#   ekf-seeded       track --method multi-user-ekf --map ekf_seed.json (no-plan map)
#   ekf-seeded+plan  the same with --floor-plan, seeded by the plan map's ekf_seed.json (whose
#                    ekf_grid_rssi_sigma_db was chosen tracking with the plan)
# A run that exits non-zero, reports "usable": false or scores no finite
# error is FAILED: counted per floor and method, never in a mean. "same
# traces" is over the traces where all six succeeded. Errors are per
# waypoint (pooled); refine's come from its JSON (per_session
# mark_errors_m), else from its CSV interpolated at the waypoint times; the
# largest gap between the CSV's mean and refine's own is printed as a check.
# Wall seconds are each command's, loading included.
# Also per floor: build-map (defaults) on the whole floor once, and the fold
# builds, with wall time and peak memory (/usr/bin/time).
# Usage: ilc_floors.sh ILOC_BINARY FLOOR_DIR... [-- refine flags...]
#        (e.g. ../shared/data/ilc/site2/F7; "site2/F7" is taken from the path)
set -eu
. "$(dirname "$0")/ilc_folds.sh"
ILOC=$1
shift
FLOORS=""
while [ $# -gt 0 ] && [ "$1" != -- ]; do FLOORS="$FLOORS $(cd "$1" && pwd)"; shift; done
[ $# -gt 0 ] && shift
WORK=${TMPDIR:-/tmp}/iloc_ilc_floors
rm -rf "$WORK"
mkdir -p "$WORK"
START=$(date +%s)
# run KIND OUT COMMAND...: OUT.json / OUT.err get stdout / stderr; appends
# "FLOOR KIND EXIT WALL_S PEAK_KB OUT SESSION" to $WORK/runs.
run() {
  _kind=$1 _out=$2
  shift 2
  _rc=0
  /usr/bin/time -o "$_out.time" -f '%e %M' "$@" > "$_out.json" 2> "$_out.err" || _rc=$?
  echo "$floor $_kind $_rc $(tail -1 "$_out.time") $_out $session" >> "$WORK/runs"
}
for d in $FLOORS; do
  floor=$(basename "$(dirname "$d")")/$(basename "$d")
  F=$WORK/$(echo "$floor" | tr / _)
  mkdir -p "$F/s"
  "$ILOC" import --format ilc --input "$d/path_data_files" --out "$F/s" --quiet > /dev/null
  session=-
  run build-whole "$F/build" "$ILOC" build-map --format ilc --input "$d/path_data_files" \
    --out "$F/whole" --quiet --json
  for k in 0 1 2 3 4; do
    ilc_fold_inputs "$d" $k "$F/$k/in"
    session=-
    run build-fold "$F/$k/build" "$ILOC" build-map --format ilc --input "$F/$k/in" \
      --out "$F/$k/m" --quiet --json
    run build-fold-plan "$F/$k/build-plan" "$ILOC" build-map --format ilc --input "$F/$k/in" \
      --out "$F/$k/mp" --quiet --json --floor-plan "$d"
    i=0
    for t in "$d"/path_data_files/*.txt; do
      if [ $((i % 5)) -eq $k ]; then
        session=$F/s/$(basename "$t" .txt).session.jsonl
        R=$F/$k/$(basename "$t" .txt)
        run pdr "$R.pdr" "$ILOC" track --method dr --format session --input "$session" --json
        run refine "$R.refine" "$ILOC" refine --format session --input "$session" \
          --map "$F/$k/m/map.json" --out "$R.refine.csv" --json --quiet "$@"
        run refine+plan "$R.refine+plan" "$ILOC" refine --format session --input "$session" \
          --map "$F/$k/mp/map.json" --out "$R.refine+plan.csv" --json --quiet --floor-plan "$d" "$@"
        run particle+plan "$R.particle+plan" "$ILOC" track --method particle --format session \
          --input "$session" --floor-plan "$d" --json
        run particle+map "$R.particle+map" "$ILOC" track --method particle --format session \
          --input "$session" --floor-plan "$d" --map "$F/$k/mp/map.json" --json
        run ekf-seeded "$R.ekf-seeded" "$ILOC" track --method multi-user-ekf --format session \
          --input "$session" --map "$F/$k/m/ekf_seed.json" --json
        run ekf-seeded+plan "$R.ekf-seeded+plan" "$ILOC" track --method multi-user-ekf \
          --format session --input "$session" --map "$F/$k/mp/ekf_seed.json" --floor-plan "$d" --json
      fi
      i=$((i + 1))
    done
  done
done
python3 - "$WORK/runs" "$(($(date +%s) - START))" <<'PY'
import bisect, csv, json, math, statistics, sys
from collections import defaultdict
METHODS = ['pdr', 'refine', 'refine+plan', 'particle+plan', 'particle+map', 'ekf-seeded',
           'ekf-seeded+plan']

def load(path):
    try:
        return json.load(open(path))
    except (OSError, ValueError):
        return None

def csv_errors(csv_path, session):
    """refine's errors at the waypoints after the first, from its CSV."""
    rows = [(float(r['t_s']), float(r['x_m']), float(r['y_m'])) for r in csv.DictReader(open(csv_path))]
    ts = [r[0] for r in rows]
    marks = [json.loads(l) for l in open(session) if '"k":"mark"' in l][1:]
    errs = []
    for m in marks:
        t = m['t_ns'] / 1e9
        j = min(max(bisect.bisect_left(ts, t), 1), len(ts) - 1)
        (t0, x0, y0), (t1, x1, y1) = rows[j - 1], rows[j]
        w = min(max((t - t0) / (t1 - t0), 0.0), 1.0) if t1 > t0 else 1.0
        errs.append(math.hypot(x0 + w * (x1 - x0) - m['x_m'], y0 + w * (y1 - y0) - m['y_m']))
    return errs

def why(out, r):
    if r and r.get('message'):
        return str(r['message'])[:90]
    lines = [l.strip() for l in open(out + '.err') if l.strip()]
    return lines[-1][:90] if lines else 'no message'

runs = defaultdict(dict)   # (floor, session) -> method -> result
builds = defaultdict(lambda: defaultdict(list))
failed_list, gap = [], 0.0
floors = []
for line in open(sys.argv[1]):
    floor, kind, rc, wall, mem, out, session = line.split()
    rc, wall = int(rc), float(wall)
    if floor not in floors:
        floors.append(floor)
    r = load(out + '.json')
    if kind.startswith('build'):
        ok = rc == 0 and r is not None and r.get('usable') is not False
        builds[floor][kind].append((ok, rc, wall, int(mem), '' if ok else why(out, r)))
        continue
    res = {'wall': wall, 'ok': False, 'errs': [], 'mean': 0.0}
    if rc == 0 and r is not None and r.get('usable') is not False:
        if kind.startswith('refine'):
            n = r.get('marks_scored', 0)
            res['mean'] = r.get('mark_error_mean_m', 0.0) if n else 0.0
            rows = r.get('per_session') or [{}]
            res['errs'] = rows[0].get('mark_errors_m', []) if n else []
            # The CSV interpolated at the waypoint times: a check of the
            # JSON's errors, and their source for a binary that has none.
            try:
                from_csv = csv_errors(out + '.csv', session) if n else []
            except (OSError, ValueError, KeyError):
                from_csv = []
            if not res['errs']:
                res['errs'] = from_csv
            if len(from_csv) != n:
                print(f'note: {out}: {n} marks scored, {len(from_csv)} waypoints after the first')
            elif n:
                gap = max(gap, abs(statistics.fmean(from_csv) - res['mean']))
        else:
            res['errs'] = r.get('mark_errors_m', [])
            res['mean'] = statistics.fmean(res['errs']) if res['errs'] else 0.0
        res['n'] = r.get('marks_scored', len(res['errs']))
        res['ok'] = all(math.isfinite(e) for e in res['errs']) and math.isfinite(res['mean'])
    if not res['ok']:
        failed_list.append(f'  {floor} {session.rsplit("/", 1)[-1].split(".")[0]} {kind}: exit {rc}, {why(out, r)}')
    runs[(floor, session)][kind] = res

def table(label, keys):
    same = [k for k in keys if all(runs[k][m]['ok'] for m in METHODS)]
    print(f'{label}: {len(keys)} traces, {len(same)} with every method ok')
    print(f'  {"":<36}{"per waypoint":^18}  |{"same traces":^14}')
    print(f'  {"method":<16}{"runs":>5}{"failed":>7}{"wpts":>6}{"mean m":>8}{"median m":>10}  |'
          f'{"wpts":>6}{"mean m":>8}{"wall s":>9}')
    for m in METHODS:
        rs = [runs[k][m] for k in keys]
        ok = [r for r in rs if r['ok']]
        n = sum(r['n'] for r in ok)
        errs = [e for r in ok for e in r['errs']]
        sn = sum(runs[k][m]['n'] for k in same)
        smean = sum(runs[k][m]['n'] * runs[k][m]['mean'] for k in same) / sn if sn else float('nan')
        mean = sum(r['n'] * r['mean'] for r in ok) / n if n else float('nan')
        med = statistics.median(errs) if errs else float('nan')
        print(f'  {m:<16}{len(rs):>5}{len(rs) - len(ok):>7}{n:>6}{mean:>8.2f}{med:>10.2f}  |'
              f'{sn:>6}{smean:>8.2f}{sum(r["wall"] for r in rs):>9.1f}')

for floor in floors:
    b = builds[floor]
    def fmt(kind):
        bs = b[kind]
        return (f'{sum(x[0] for x in bs)}/{len(bs)} ok, {sum(x[2] for x in bs):.1f} s, '
                f'peak {max(x[3] for x in bs) / 1024:.0f} MB')
    w = b['build-whole'][0]
    whole = 'ok' if w[0] else f'FAILED (exit {w[1]}: {w[4]})'
    print(f'{floor} build-map: whole floor with defaults {whole}, {w[2]:.1f} s, peak {w[3] / 1024:.0f} MB;'
          f' folds {fmt("build-fold")}; folds with plan {fmt("build-fold-plan")}')
    for kind in ('build-fold', 'build-fold-plan'):
        for k, x in enumerate(b[kind]):
            if not x[0]:
                print(f'  {kind} {k} FAILED (exit {x[1]}: {x[4]})')
    table(floor, [k for k in runs if k[0] == floor])
if len(floors) > 1:
    table('all ' + ' '.join(floors), list(runs))
print(f'refine\'s CSV at the waypoints: mean at most {gap:.3f} m from refine\'s own; '
      f'pdr = track --method dr; total wall {sys.argv[2]} s')
if failed_list:
    print(f'failed runs ({len(failed_list)}):')
    print('\n'.join(failed_list))
PY
