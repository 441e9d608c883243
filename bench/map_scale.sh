#!/bin/sh
# The offline solver at 0.1M, 0.3M and 1M RSSI residuals (venue scenario, 100
# APs, 2 threads), one process per size. Usage: map_scale.sh BUILD_DIR [flags]
set -eu
b="$1/bin/map_builder_scale"
shift
"$b" --sessions 14 --duration-s 600 --aps 100 "$@"
"$b" --sessions 20 --duration-s 1300 --aps 100 "$@"
"$b" --sessions 40 --duration-s 2100 --aps 100 "$@"
