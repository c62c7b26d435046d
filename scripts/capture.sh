#!/usr/bin/env bash
# Regenerates the capture-effect figures of EVALUATION.md (issue 17) with the `floor` command:
# random-pose queries rendered with a real camera's effects, localized against a map of the
# same floor, scored against the exact truth the synthesis keeps (the floor point under the
# image centre and the local rotation there). Prints markdown to stdout; data goes to OUT
# (default /tmp/floor-capture).
#
#   bash scripts/capture.sh [OUT]
#   QUERIES=200 (goal runs), SWEEP_QUERIES=100 (per-effect sweeps), SWEEP=0 skips the sweeps,
#   FLOOR=path uses that binary instead of building one.
#   Every table has the paper's pipeline beside ours (`floor map --paper`, `floor eval --paper`:
#   its model, embedding kNN, a homography per neighbour, neighbour positions clustered):
#   its success and median on the same frames against a map of the same images.
#   The OpenCV comparison runs when the binary was built with `--features opencv` (this
#   script builds it so if libopencv-dev is installed, else without).
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-/tmp/floor-capture}
QUERIES=${QUERIES:-200}
SWEEP_QUERIES=${SWEEP_QUERIES:-100}
SWEEP=${SWEEP:-1}
if [ -z "${FLOOR:-}" ]; then
    if pkg-config --exists opencv4 2>/dev/null; then
        cargo build --release -q -p floor-cli --features opencv
    else
        cargo build --release -q -p floor-cli
    fi
    FLOOR=${CARGO_TARGET_DIR:-target}/release/floor
fi
OPENCV=$("$FLOOR" baseline --help >/dev/null 2>&1 && echo 1 || echo 0)
export OPENCV
mkdir -p "$OUT"
# The camera of the goals: the half preset (404 x 304 px, 0.27 mm/px) behind a lens of focal
# length 1.2 x width with k1 = 0.04, calibrated (the lens is in dataset.toml).
CAMERA=(--half --focal-px 485 --area 0.1)
LENS=${LENS:-0.04}
# Every effect of the goals at once.
ALL=tilt=1.5,height=0.02,blur=5,gradient=0.35,debris=0.15,jpeg=55-95

echo "Machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs); load $(cut -d' ' -f1-3 /proc/loadavg)"
echo "Commit $(git rev-parse --short HEAD); command: bash scripts/capture.sh $OUT ($(date -u +%F)); OpenCV comparison: $([ $OPENCV = 1 ] && echo yes || echo 'no (built without opencv)')"
echo

# A map of floor $1 (texture) at $2 (folder), rendered clean: a robot maps slowly, and the
# map's own capture is issue 16's survey, measured by scripts/survey.sh.
make_map() {
    local texture=$1 dir=$2
    if [ ! -f "$dir/map.fmap" ]; then
        "$FLOOR" synth --out "$dir" --texture "$texture" "${CAMERA[@]}" --k1="${3:-$LENS}" --queries 0 --quiet >/dev/null
        "$FLOOR" map --dataset "$dir/map" --out "$dir/map.fmap" --quiet 2>/dev/null
    fi
    if [ ! -f "$dir/map-paper.fmap" ]; then
        "$FLOOR" map --paper --dataset "$dir/map" --out "$dir/map-paper.fmap" --quiet 2>/dev/null
    fi
}

# Queries of floor $1 with capture $2 into $3, against the map in $4, $5 of them, with the
# lens k1 = $6 and extra synth options after; then eval into $3/eval.json. The map set of this
# run is one frame (spacing 1 m), unused: the floor and the query poses depend only on the
# seed, so every run sees the same floor and the same poses.
run_queries() {
    local texture=$1 capture=$2 dir=$3 mapdir=$4 n=$5 k1=$6; shift 6
    rm -rf "$dir"
    "$FLOOR" synth --out "$dir" --texture "$texture" "${CAMERA[@]}" --k1="$k1" --queries "$n" --quiet \
        --map-capture none --query-capture "$capture" --spacing 1 "$@" >/dev/null
    "$FLOOR" eval --map "$mapdir/map.fmap" --dataset "$dir/query" --json --quiet --run "$dir/run" \
        > "$dir/eval.json" 2>/dev/null
    "$FLOOR" eval --paper --map "$mapdir/map-paper.fmap" --dataset "$dir/query" --json --quiet \
        > "$dir/eval-paper.json" 2>/dev/null
}

baseline() {
    local dir=$1 mapdir=$2
    [ $OPENCV = 1 ] || return 0
    "$FLOOR" baseline --map "$mapdir/map.fmap" --map-dataset "$mapdir/map" --dataset "$dir/query" \
        --json "$dir/baseline.json" >/dev/null 2>&1
}

row() {
    python3 - "$@" <<'PY'
import json, os, sys, collections
label, d = sys.argv[1], sys.argv[2]
plain = len(sys.argv) > 3
e = json.load(open(os.path.join(d, "eval.json")))
kinds = collections.Counter()
import csv
with open(os.path.join(d, "run", "frames.csv"), newline="") as f:
    for row in csv.DictReader(f):
        kinds[row["estimator"] or "failed"] += 1
picked = ", ".join(f"{k} {v}" for k, v in kinds.most_common())
cells = [label, f"{100 * e['success_rate']:.1f} %", f"{e['median_position_mm']:.4f}",
         f"{e['p95_position_mm']:.4f}", f"{e['median_rotation_deg']:.4f}", picked]
b = os.path.join(d, "baseline.json")
if os.path.exists(b) and not plain:
    j = json.load(open(b))
    cv = j["opencv"]
    cells += [f"{cv['median_position_mm']:.4f}", f"{e['median_position_mm'] / cv['median_position_mm']:.2f}"]
elif not plain and os.environ.get("OPENCV") == "1":
    cells += ["not run", ""]
p = json.load(open(os.path.join(d, "eval-paper.json")))
cells += [f"{100 * p['success_rate']:.1f} %", f"{p['median_position_mm']:.2f}"]
print("| " + " | ".join(cells) + " |")
PY
}

header() {
    if [ $OPENCV = 1 ] && [ "${2:-}" != plain ]; then
        echo "| $1 | success | median (mm) | p95 (mm) | median yaw (deg) | estimator per frame | OpenCV median (mm) | ours / OpenCV | paper's pipeline: success | paper's pipeline: median (mm) |"
        echo "|---|---|---|---|---|---|---|---|---|---|"
    else
        echo "| $1 | success | median (mm) | p95 (mm) | median yaw (deg) | estimator per frame | paper's pipeline: success | paper's pipeline: median (mm) |"
        echo "|---|---|---|---|---|---|---|---|"
    fi
}

echo "### Every effect at once ($ALL, calibrated k1 = 0.04), $QUERIES random-pose queries"
echo
header "floor (capture)"
for texture in epoxy asphalt; do
    make_map "$texture" "$OUT/map-$texture"
    for capture in none "$ALL"; do
        tag=$(echo "$texture-$capture" | tr -c 'a-zA-Z0-9-' '_')
        run_queries "$texture" "$capture" "$OUT/$tag" "$OUT/map-$texture" "$QUERIES" "$LENS"
        baseline "$OUT/$tag" "$OUT/map-$texture"
        row "$texture ($capture)" "$OUT/$tag"
    done
    for change in 0.1; do
        tag=$texture-change-$change
        run_queries "$texture" none "$OUT/$tag" "$OUT/map-$texture" "$QUERIES" "$LENS" --floor-change "$change"
        row "$texture (floor change $change)" "$OUT/$tag"
    done
done
echo "(epoxy is a floor kind the default model was trained on, asphalt one it never saw)"
echo
echo "### The lens: calibrated distortion against none, and distortion left uncalibrated (epoxy, no other effect)"
echo
header "lens" plain
for k1 in 0 -0.04; do
    make_map epoxy "$OUT/map-lens$k1" "$k1"
    run_queries epoxy none "$OUT/lens$k1" "$OUT/map-lens$k1" "$QUERIES" "$k1"
    row "k1 = $k1, calibrated" "$OUT/lens$k1" plain
done
for k1 in 0.04; do
    row "k1 = $k1, calibrated (the epoxy row above)" "$OUT/epoxy-none_" plain
done
for k1 in 0.01 0.04; do
    run_queries epoxy none "$OUT/hidden$k1" "$OUT/map-lens0" "$QUERIES" "$k1" --hide-lens
    row "k1 = $k1, not calibrated (an ideal camera in dataset.toml)" "$OUT/hidden$k1" plain
done

[ "$SWEEP" = 1 ] || exit 0
echo
echo "### Each effect alone on epoxy, $SWEEP_QUERIES queries per row, until success drops below 99 %"
echo
sweep() {
    local name=$1; shift
    header "$name" plain
    for level in "$@"; do
        tag=sweep-$(echo "$name-$level" | tr -c 'a-zA-Z0-9-' '_')
        case $name in
            floor-change) run_queries epoxy none "$OUT/$tag" "$OUT/map-epoxy" "$SWEEP_QUERIES" "$LENS" --floor-change "$level" ;;
            *) run_queries epoxy "$name=$level" "$OUT/$tag" "$OUT/map-epoxy" "$SWEEP_QUERIES" "$LENS" ;;
        esac
        row "$level" "$OUT/$tag" plain
        ok=$(python3 -c "import json; print(int(json.load(open('$OUT/$tag/eval.json'))['success_rate'] >= 0.99))")
        [ "$ok" = 1 ] || break
    done
    echo
}
sweep tilt 1.5 3 5 8
sweep height 0.02 0.05 0.1 0.19
sweep blur 5 12 20 30
sweep gradient 0.35 0.6 0.85
sweep hotspot 0.3 0.6 1
sweep jpeg 55-55 25-25 10-10 1-1
sweep debris 0.15 0.3 0.5 0.7
sweep floor-change 0.1 0.2 0.4 0.6
