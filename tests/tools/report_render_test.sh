#!/bin/sh
# Opens a build-map report in headless Chromium: every expected figure must
# draw (the page's own check fills body[data-rendered]) with no script error
# or console message, and a screenshot must come out.
# Usage: report_render_test.sh ILOC DATA_DIR WORK_DIR
# Exit 77 (skipped) when Chromium is not installed (`make deps` installs it).
set -eu
ILOC=$1
DATA=$2
WORK=$3
CHROMIUM=$(command -v chromium || command -v chromium-browser || true)
if [ -z "$CHROMIUM" ]; then
  echo "SKIP: chromium is not installed (make deps installs it as root)"
  exit 77
fi
rm -rf "$WORK"
mkdir -p "$WORK"
"$ILOC" build-map --input "$DATA" --truth "$DATA/truth.json" --out "$WORK/map" --quiet > /dev/null
browse() {
  "$CHROMIUM" --headless --no-sandbox --disable-gpu --no-first-run --user-data-dir="$WORK/profile" \
    --enable-logging=stderr --v=0 --virtual-time-budget=10000 "$@"
}
browse --dump-dom "file://$WORK/map/report.html" > "$WORK/dom.html" 2> "$WORK/console.txt"
expected="floor trajectories error-along error-cdf path-loss radio-map similarity knn-error convergence"
rendered=$(sed -n 's/.*data-rendered="\([^"]*\)".*/\1/p' "$WORK/dom.html" | head -1)
if [ "$rendered" != "$expected" ]; then
  echo "FAIL: figures drawn: '$rendered'"
  echo "      expected:      '$expected'"
  exit 1
fi
if grep -q 'data-errors=' "$WORK/dom.html"; then
  echo "FAIL: script errors: $(grep -o 'data-errors="[^"]*"' "$WORK/dom.html")"
  exit 1
fi
if grep ':CONSOLE' "$WORK/console.txt"; then
  echo "FAIL: the page wrote to the console (above)"
  exit 1
fi
browse --hide-scrollbars --window-size=1300,3000 --screenshot="$WORK/report.png" \
  "file://$WORK/map/report.html" > /dev/null 2>&1
if [ ! -s "$WORK/report.png" ]; then
  echo "FAIL: no screenshot"
  exit 1
fi
echo "ok: $rendered; screenshot $WORK/report.png"
