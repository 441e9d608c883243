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

ILC=../shared/data/ilc
if [ -d "$ILC" ]; then
  echo
  echo "== 4. import the shared ILC recordings ($ILC)"
  "$ILOC" import --format ilc --input "$ILC" --out "$OUT/ilc"
fi

echo
echo "outputs:"
echo "  $OUT/sim/   sessions and truth remade by iloc simulate"
[ -d "$OUT/ilc" ] && echo "  $OUT/ilc/   one iloc.session/1 file per ILC trace"
exit 0
