#!/bin/sh
# Remakes the bundled sample sessions exactly. Usage: make_data.sh ILOC OUT
set -eu
ILOC=$1
OUT=$2
"$ILOC" simulate --scenario corridor --seed 2014 --imu-rate-hz 25 --out "$OUT/corridor" --quiet
"$ILOC" simulate --scenario attic --seed 2014 --out "$OUT/attic" --quiet
