#!/bin/sh
# A real Slurm cluster of one node on localhost (issue #20): munged, slurmctld
# and slurmd are started here with their config, keys, state and logs in a
# temp folder, and stopped at the end. `iloc plan` of data/ and of a
# three-floor venue made by the simulator run as job arrays of
# tests/cluster/build_floor.sbatch (the script in docs/scaling-out.md); every
# task must exit as its plan line run serially does, and every file of every
# floor's output folder must be byte for byte the serial run's.
# Usage: slurm_array_test.sh ILOC SOURCE_DIR
# Exit 77 (skipped) when Slurm or MUNGE is not installed (`make deps`
# installs them as root). ILOC_SLURM_TEST_KEEP=1 keeps the temp folder.
set -eu
PATH=$PATH:/usr/sbin:/sbin
for c in munged slurmctld slurmd sbatch sinfo squeue scontrol scancel; do
  if ! command -v "$c" > /dev/null 2>&1; then
    echo "SKIP: '$c' is not installed (make deps installs munge, slurmctld, slurmd and slurm-client as root)"
    exit 77
  fi
done
[ $# = 2 ] && [ -x "$1" ] && [ -f "$1" ] && [ -d "$2/data" ] || {
  echo "usage: $0 ILOC SOURCE_DIR (an iloc executable and the source folder, with data/)"
  exit 1
}
ILOC=$(cd "$(dirname "$1")" && pwd)/$(basename "$1")
SRC=$(cd "$2" && pwd)
# No daemon outlives the test by more than this, even if the test is killed.
LIFE=${ILOC_SLURM_TEST_LIFETIME:-600}
T=$(mktemp -d "${TMPDIR:-/tmp}/iloc-slurm.XXXXXX")
T=$(cd "$T" && pwd)
PIDS=""  # slurmd slurmctld munged, in the order they are stopped
JOBS=""  # set once jobs may be queued

stop() {  # stop PID: TERM, then KILL after 10 s
  kill "$1" 2> /dev/null || return 0
  i=0
  while kill -0 "$1" 2> /dev/null && [ $i -lt 100 ]; do sleep 0.1; i=$((i + 1)); done
  kill -9 "$1" 2> /dev/null || true
  wait "$1" 2> /dev/null || true
}
cleanup() {
  rc=$?
  set +e
  trap - EXIT INT TERM HUP
  if [ -n "$JOBS" ]; then
    # Jobs first, so that no slurmstepd is left behind.
    timeout 10 scancel --quiet --user="$(id -un)" 2> /dev/null
    i=0
    while [ -n "$(timeout 5 squeue -h -o %i 2> /dev/null)" ] && [ $i -lt 30 ]; do
      sleep 0.5; i=$((i + 1))
    done
  fi
  for p in $PIDS; do stop "$p"; done
  if [ "$rc" != 0 ]; then
    # The daemons' stderr (in the foreground: all they log).
    for f in "$T"/log/*.out; do
      [ -s "$f" ] && { echo "---- $f (last 30 lines)"; tail -n 30 "$f"; }
    done
  fi
  if [ "${ILOC_SLURM_TEST_KEEP:-0}" = 1 ]; then echo "kept $T"; else rm -rf "$T"; fi
  exit "$rc"
}
trap cleanup EXIT
trap 'exit 130' INT TERM HUP
fail() { echo "FAIL: $*"; exit 1; }

# ---- the cluster: config, key, ports
HOST=$(hostname -s)
USER_NAME=$(id -un)
# CPUs=... RealMemory=... of this machine, as slurmd measures them.
RES=$(slurmd -C | sed -n 's/^NodeName=[^ ]* //p' | head -n 1)
CPUS=$(echo "$RES" | sed -n 's/.*CPUs=\([0-9]*\).*/\1/p')
MEM=$(echo "$RES" | sed -n 's/.*RealMemory=\([0-9]*\).*/\1/p')
[ -n "$CPUS" ] && [ -n "$MEM" ] || fail "slurmd -C: '$RES'"
# The job script asks for 2 CPUs and 4 GB; a smaller machine gets less
# (and the serial run the same --threads).
CPT=2
OVERRIDE=""
if [ "$CPUS" -lt 2 ]; then CPT=1; OVERRIDE="--cpus-per-task=1"; fi
if [ "$MEM" -lt 4096 ]; then OVERRIDE="$OVERRIDE --mem=${MEM}M"; fi
# Two free TCP ports (slurmctld, slurmd), from one derived from our PID.
USED=$(awk 'FNR > 1 { split($2, a, ":"); print a[2] }' /proc/net/tcp /proc/net/tcp6 2> /dev/null || true)
PORT=$((20000 + $$ % 20000 * 2 % 20000))
while echo "$USED" | grep -qixE "$(printf '%04X|%04X' $PORT $((PORT + 1)))"; do PORT=$((PORT + 2)); done

mkdir -p "$T/munge" "$T/state" "$T/spool" "$T/log" "$T/run" "$T/logs"
# munged wants its socket's folders searchable by all, its key private.
chmod 755 "$T" "$T/munge"
if command -v mungekey > /dev/null 2>&1; then
  mungekey --create --keyfile="$T/munge/munge.key"
else
  dd if=/dev/urandom of="$T/munge/munge.key" bs=1024 count=1 2> /dev/null
fi
chmod 600 "$T/munge/munge.key"
: > "$T/plugstack.conf"
cat > "$T/slurm.conf" << EOF
ClusterName=iloc-test
SlurmctldHost=$HOST(127.0.0.1)
SlurmctldPort=$PORT
SlurmdPort=$((PORT + 1))
SlurmUser=$USER_NAME
SlurmdUser=$USER_NAME
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$T/munge/munge.socket
StateSaveLocation=$T/state
SlurmdSpoolDir=$T/spool
SlurmctldPidFile=$T/run/slurmctld.pid
SlurmdPidFile=$T/run/slurmd.pid
SlurmctldLogFile=$T/log/slurmctld.log
SlurmdLogFile=$T/log/slurmd.log
PlugStackConfig=$T/plugstack.conf
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SwitchType=switch/none
MpiDefault=none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
SchedulerType=sched/builtin
SchedulerParameters=batch_sched_delay=0
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MailProg=/bin/true
ReturnToService=2
MinJobAge=600
NodeName=$HOST NodeAddr=127.0.0.1 $RES State=UNKNOWN
PartitionName=iloc Nodes=$HOST Default=YES MaxTime=INFINITE State=UP
EOF
# Only this cluster: nothing from an outer Slurm job or the user's defaults.
for v in $(env | sed -n 's/^\(S\(LURM\|BATCH\|QUEUE\|INFO\)_[A-Za-z0-9_]*\)=.*/\1/p'); do unset "$v"; done
export SLURM_CONF="$T/slurm.conf"

# ---- start the services (in the foreground of a background job each)
timeout "$LIFE" munged --foreground --key-file="$T/munge/munge.key" \
  --socket="$T/munge/munge.socket" --pid-file="$T/munge/munged.pid" \
  --seed-file="$T/munge/munged.seed" > "$T/log/munged.out" 2>&1 &
PIDS=$!
i=0
until [ -S "$T/munge/munge.socket" ]; do
  i=$((i + 1)); [ $i -le 100 ] || fail "munged did not start in 10 s"; sleep 0.1
done
timeout "$LIFE" slurmctld -D -f "$SLURM_CONF" > "$T/log/slurmctld.out" 2>&1 &
PIDS="$! $PIDS"
timeout "$LIFE" slurmd -D -f "$SLURM_CONF" -N "$HOST" > "$T/log/slurmd.out" 2>&1 &
PIDS="$! $PIDS"

# ---- the inputs and their plans
mkdir -p "$T/venue"
for f in 1 2 3; do
  # The simulator writes floor F1: each floor's sessions get their floor
  # (and an id of their own) in the header line.
  d="$T/venue/F$f"
  "$ILOC" simulate --scenario venue --seed $((20 + f)) --sessions 2 --duration-s 60 \
    --width-m 30 --height-m 20 --aps 8 --out "$d/sim" --quiet > /dev/null || fail "iloc simulate"
  for s in "$d"/sim/*.session.jsonl; do
    id=$(basename "$s" .session.jsonl)
    sed "1s/\"floor\":\"F1\"/\"floor\":\"F$f\"/; 1s/\"id\":\"$id\"/\"id\":\"$id-F$f\"/" "$s" \
      > "$d/$id-F$f.session.jsonl"
  done
  rm -r "$d/sim"
done
"$ILOC" plan --input "$SRC/data" --out-root "$T/maps/data" --iloc "$ILOC" --out "$T/data.plan" --quiet > /dev/null ||
  fail "iloc plan data/"
"$ILOC" plan --input "$T/venue" --out-root "$T/maps/venue" --iloc "$ILOC" --out "$T/venue.plan" --quiet > /dev/null ||
  fail "iloc plan venue"
[ "$(wc -l < "$T/venue.plan")" = 3 ] || fail "venue plan: $(wc -l < "$T/venue.plan") jobs, not 3"

# ---- serially: each plan line with sh, the --threads the jobs get
mkdir -p "$T/serial-logs"
for name in data venue; do
  k=0
  while IFS= read -r line; do
    rc=0
    sh -c "$line --threads $CPT" < /dev/null > "$T/serial-logs/$name.$k.out" 2>&1 || rc=$?
    echo "$k $rc" >> "$T/$name.serial"
    k=$((k + 1))
  done < "$T/$name.plan"
done
mv "$T/maps" "$T/serial"  # the jobs write the same paths again

# ---- on the cluster (up while the above ran): one array per plan
i=0
until [ "$(sinfo -h -n "$HOST" -o %T 2> /dev/null)" = idle ]; do
  i=$((i + 1)); [ $i -le 120 ] || fail "node $HOST not idle after 60 s: $(sinfo -N 2>&1)"
  sleep 0.5
done
echo "cluster up: node $HOST ($RES), ports $PORT $((PORT + 1)), in $T"
cd "$T"
JOBS=1
for name in data venue; do
  PLAN="$T/$name.plan"
  n=$(wc -l < "$PLAN")
  # shellcheck disable=SC2086
  id=$(sbatch --parsable $OVERRIDE --array=0-$((n - 1)) --export=ALL,PLAN="$PLAN" \
    "$SRC/tests/cluster/build_floor.sbatch") || fail "sbatch $name"
  echo "${id%%;*}" > "$T/$name.job"
done
i=0
while :; do
  q=$(squeue -h -o %i) || fail "squeue failed"
  [ -n "$q" ] || break
  i=$((i + 1)); [ $i -le 600 ] || fail "jobs not done after 300 s: $q"
  sleep 0.5
done

# ---- checks
for name in data venue; do
  job=$(cat "$T/$name.job")
  scontrol -o show job "$job" > "$T/$name.scontrol" || fail "scontrol show job $job"
  # "K exit-code signal" per array task
  sed -n 's/.* ArrayTaskId=\([0-9]*\) .* ExitCode=\([0-9]*\):\([0-9]*\).*/\1 \2 \3/p' \
    "$T/$name.scontrol" | sort -n > "$T/$name.exits"
  awk '$3 != 0 { exit 1 }' "$T/$name.exits" || fail "$name: a task was killed: $(cat "$T/$name.exits")"
  cut -d ' ' -f 1,2 "$T/$name.exits" > "$T/$name.array"
  if ! cmp -s "$T/$name.serial" "$T/$name.array"; then
    echo "serial (task exit):"; cat "$T/$name.serial"
    echo "array (task exit):"; cat "$T/$name.array"
    cat "$T/$name.scontrol"
    fail "$name: the array tasks' exits are not the serial run's"
  fi
  # What each task printed (its JSON report, or its error), but timings
  # and the progress lines (--progress log: each with its elapsed time).
  notime='/_seconds"/d; /^iloc [a-z-]*: [0-9]*\.[0-9] s: /d'
  while read -r k code; do
    log="$T/logs/${job}_$k.out"
    [ -f "$log" ] || fail "no $log"
    [ "$code" != 0 ] || grep -q '^iloc build-map: [0-9]*\.[0-9] s: reading 1' "$log" ||
      fail "$name task $k: no progress lines in its log $log"
    sed "$notime" "$T/serial-logs/$name.$k.out" > "$T/serial-logs/$name.$k.notime"
    sed "$notime" "$log" | cmp -s - "$T/serial-logs/$name.$k.notime" ||
      fail "$name task $k printed other than serially: diff $log $T/serial-logs/$name.$k.out"
    echo "  $name task $k: exit $code, as serially"
  done < "$T/$name.array"
done
(cd "$T/serial" && find . -type f | sort) > "$T/serial.files"
(cd "$T/maps" && find . -type f | sort) > "$T/array.files"
if ! cmp -s "$T/serial.files" "$T/array.files"; then
  diff "$T/serial.files" "$T/array.files" || true
  fail "the jobs wrote other files than the serial run"
fi
[ -s "$T/array.files" ] || fail "no map written"
nfiles=0
while IFS= read -r f; do
  cmp "$T/serial/$f" "$T/maps/$f" || fail "$f differs from the serial run"
  nfiles=$((nfiles + 1))
done < "$T/array.files"
floors=$(sed -n 's#^\./\(.*\)/map\.json$#\1#p' "$T/array.files" | tr '\n' ' ')
[ "$(echo "$floors" | wc -w)" -ge 4 ] || fail "maps for '$floors' only"
echo "ok: $nfiles files byte for byte the serial run's, floors: $floors"
