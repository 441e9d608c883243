#!/bin/sh
# Opens build-map reports in headless Chromium: every expected figure must
# draw (the page's own check fills body[data-rendered]) and every expected
# section must show its first line (body[data-sections]), with no script
# error or console message, and a screenshot must come out. Three folders:
#   corridor  data/corridor with its truth (every figure)
#   nightly   a simulated venue's second night against the first night's map
#             (--prior-map): the changes section with its figure
#   plan      three ILC site2 F3 traces with --floor-plan: the plan drawn under
#             the figures (body[data-plan-shapes], as many as the page has)
# and the index of a night across floors (iloc report --plan-root): iloc plan
# over data/ (corridor builds; attic, without IMU, fails), each line run as a
# job array task would (its log in logs/1_K.out), then the index: every
# thumbnail drawn (body[data-rendered]), every job a row (the count from the
# plan's lines), no script error or console message; and the same page with
# the thumbnail's data removed: not drawn.
# Usage: report_render_test.sh ILOC DATA_DIR WORK_DIR [SHARED_DATA_DIR]
# SHARED_DATA_DIR defaults to DATA_DIR/../../shared/data (the project's
# ../shared/data); without its ilc/site2/F3 the plan folder is skipped with a
# message. Exit 77 (skipped) when Chromium is not installed (`make deps`
# installs it).
set -eu
ILOC=$1
DATA=$2
WORK=$3
SHARED=${4:-$(dirname "$DATA")/../../shared/data}
CHROMIUM=$(command -v chromium || command -v chromium-browser || true)
if [ -z "$CHROMIUM" ]; then
  echo "SKIP: chromium is not installed (make deps installs it as root)"
  exit 77
fi
rm -rf "$WORK"
mkdir -p "$WORK"
browse() {
  "$CHROMIUM" --headless --no-sandbox --disable-gpu --no-first-run --user-data-dir="$WORK/profile" \
    --enable-logging=stderr --v=0 --virtual-time-budget=10000 "$@"
}
# quiet NAME: no script error in $WORK/NAME.dom.html, nothing on the console.
quiet() {
  if grep -q 'data-errors=' "$WORK/$1.dom.html"; then
    echo "FAIL ($1): script errors: $(grep -o 'data-errors="[^"]*"' "$WORK/$1.dom.html")"
    exit 1
  fi
  if grep ':CONSOLE' "$WORK/$1.console.txt"; then
    echo "FAIL ($1): the page wrote to the console (above)"
    exit 1
  fi
}
# check NAME EXPECTED_FIGURES EXPECTED_SECTIONS: the report of $WORK/NAME.
check() {
  name=$1
  page="$WORK/$name/report.html"
  browse --dump-dom "file://$page" > "$WORK/$name.dom.html" 2> "$WORK/$name.console.txt"
  rendered=$(sed -n 's/.*data-rendered="\([^"]*\)".*/\1/p' "$WORK/$name.dom.html" | head -1)
  if [ "$rendered" != "$2" ]; then
    echo "FAIL ($name): figures drawn: '$rendered'"
    echo "      expected:             '$2'"
    exit 1
  fi
  sections=$(sed -n 's/.*data-sections="\([^"]*\)".*/\1/p' "$WORK/$name.dom.html" | head -1)
  if [ "$sections" != "$3" ]; then
    echo "FAIL ($name): sections shown: '$sections'"
    echo "      expected:              '$3'"
    exit 1
  fi
  quiet "$name"
  browse --hide-scrollbars --window-size=1300,3000 --screenshot="$WORK/$name.png" \
    "file://$page" > /dev/null 2>&1
  if [ ! -s "$WORK/$name.png" ]; then
    echo "FAIL ($name): no screenshot"
    exit 1
  fi
  echo "ok ($name): $rendered; sections: $sections; screenshot $WORK/$name.png"
}

"$ILOC" build-map --input "$DATA" --truth "$DATA/truth.json" --out "$WORK/corridor" --quiet > /dev/null
check corridor "floor trajectories error-along error-cdf path-loss radio-map similarity knn-error convergence" "set-aside"

# Two nights of a simulated venue: 4 APs moved by 8 m and 2 removed.
sim="$ILOC simulate --scenario venue --seed 5 --sessions 4 --aps 20 --duration-s 240 --width-m 60 --height-m 40 --quiet"
$sim --out "$WORK/night1" > /dev/null
$sim --moved-aps 4 --move-m 8 --removed-aps 2 --out "$WORK/night2" > /dev/null
"$ILOC" build-map --input "$WORK/night1" --out "$WORK/map1" --quiet > /dev/null
"$ILOC" build-map --input "$WORK/night2" --prior-map "$WORK/map1/map.json" --out "$WORK/nightly" --quiet > /dev/null
check nightly "floor changes trajectories path-loss radio-map similarity knn-error convergence" "changes set-aside"

F3="$SHARED/ilc/site2/F3"
if [ -d "$F3" ]; then
  P="$F3/path_data_files"
  "$ILOC" build-map --format ilc --input "$P/5dd38ffd27889b0006b76aca.txt" "$P/5dd38fff44333f00067aa387.txt" \
    "$P/5dd3901227889b0006b76ad4.txt" --floor-plan "$F3" --out "$WORK/plan" --quiet > /dev/null
  check plan "floor trajectories path-loss radio-map similarity knn-error convergence" "set-aside"
  drawn=$(sed -n 's/.*data-plan-shapes="\([0-9]*\)".*/\1/p' "$WORK/plan.dom.html" | head -1)
  in_page=$(grep -o 'class="plan-[a-z]*"' "$WORK/plan/report.html" | wc -l)
  if [ -z "$drawn" ] || [ "$drawn" -ne "$in_page" ] || [ "$in_page" -lt 276 ]; then
    echo "FAIL (plan): floor plan shapes drawn: '$drawn' of $in_page in the page (at least 276: F3's outline and shops once)"
    exit 1
  fi
  echo "ok (plan): $drawn floor plan shapes drawn"
else
  echo "SKIP (plan): $F3 is missing (the shared ILC data): the floor plan is not checked"
fi

# The index of a night: the plan of data/, its lines run one after the other.
night="$WORK/night"
mkdir -p "$night/logs"
"$ILOC" plan --input "$(dirname "$DATA")" --out-root "$night/maps" --iloc "$ILOC" --out "$night/plan.txt" > /dev/null
k=0
while IFS= read -r line; do
  sh -c "$line" > "$night/logs/1_$k.out" 2>&1 || true
  k=$((k + 1))
done < "$night/plan.txt"
"$ILOC" report --plan-root "$night/maps" --plan "$night/plan.txt" --logs "$night/logs" \
  --out "$night/index.html" > /dev/null
page="$night/index.html"
browse --dump-dom "file://$page" > "$WORK/index.dom.html" 2> "$WORK/index.console.txt"
rendered=$(sed -n 's/.*data-rendered="\([^"]*\)".*/\1/p' "$WORK/index.dom.html" | head -1)
thumbs=$(sed -n 's/.*data-thumbnails="\([0-9]*\)".*/\1/p' "$WORK/index.dom.html" | head -1)
if [ "$rendered" != "corridor_F1" ] || [ "$thumbs" != "1" ]; then
  echo "FAIL (index): thumbnails drawn: '$rendered' of $thumbs; expected: 'corridor_F1' of 1"
  exit 1
fi
jobs=$(grep -c . "$night/plan.txt")
if [ "$jobs" -lt 2 ]; then
  echo "FAIL (index): iloc plan wrote $jobs lines for data/; expected corridor and attic"
  exit 1
fi
# Every job a row: corridor built, the others failed.
if ! grep -q "$jobs floors: 1 built, 0 not usable, $((jobs - 1)) failed." "$page" ||
   ! grep -q 'no IMU samples, no dead reckoning' "$page"; then
  echo "FAIL (index): the page does not list attic_F1 as failed with its reason"
  exit 1
fi
quiet index
# An empty plot (the thumbnail's grid, frame and legend, its data group
# emptied) is not "drawn": the check counts data inside the plot's clip group.
perl -0pe 's/(<g clip-path="url\(#[^"]*\)">\n).*?(<\/g>\n<text x=)/$1$2/s' "$page" > "$night/empty.html"
browse --dump-dom "file://$night/empty.html" > "$WORK/empty.dom.html" 2> /dev/null
if ! grep -q 'data-rendered=""' "$WORK/empty.dom.html"; then
  echo "FAIL (index): an empty thumbnail counts as drawn: $(grep -o 'data-rendered="[^"]*"' "$WORK/empty.dom.html")"
  exit 1
fi
browse --hide-scrollbars --window-size=1300,1000 --screenshot="$WORK/index.png" "file://$page" > /dev/null 2>&1
if [ ! -s "$WORK/index.png" ]; then
  echo "FAIL (index): no screenshot"
  exit 1
fi
echo "ok (index): thumbnails drawn: $rendered; 1 built, 1 failed; screenshot $WORK/index.png"
