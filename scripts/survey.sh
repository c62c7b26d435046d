#!/usr/bin/env bash
# Regenerates the survey figures of EVALUATION.md and BENCHMARKS.md with the `floor` command:
# a floor mapped from a survey drive without ground truth, judged against the truth that the
# synthesis keeps outside the dataset, after one rigid alignment. Prints markdown to stdout;
# data goes to OUT (default /tmp/floor-survey).
#
#   bash scripts/survey.sh [OUT]
#   LARGE=1 adds the 1 m x 1 m survey (about 2300 frames; 4 min to render, 2-3 min to map).
#   STRIPS=0 leaves out the featureless-strip surveys.
#   FLOOR=path uses that binary instead of building one.
#   Each table ends with the paper's pipeline on the default keyframes: the same survey, the map
#   built with `--paper` (its model) and the queries located with `--paper`.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-/tmp/floor-survey}
if [ -z "${FLOOR:-}" ]; then
    cargo build --release -q -p floor-cli
    FLOOR=${CARGO_TARGET_DIR:-target}/release/floor
fi
# Capture effects of a robot's survey: 0.3 m/s with a 0.5 ms exposure (0.15 mm of motion blur),
# read and shot noise, soft focus, vignetting.
EFFECTS=(--half --read-noise 0.004 --shot-noise 1e-4 --defocus-px 0.4 --vignetting 0.1 --exposure 0.0005 --speed 0.3)
mkdir -p "$OUT"

echo "Machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs); load $(cut -d' ' -f1-3 /proc/loadavg)"
echo "Commit $(git rev-parse --short HEAD); command: bash scripts/survey.sh $OUT ($(date -u +%F))"

# One survey -> map -> align -> eval row. $1 name, $2 data dir, $3 survey dir, then map options.
# With PAPER=1 the map and the queries run the paper's pipeline (`--paper`).
survey_row() {
    local name=$1 data=$2 survey=$3; shift 3
    local paper=()
    [ "${PAPER:-0}" = 1 ] && paper=(--paper)
    local tag
    tag=$(basename "$data")_$(echo "$name" | tr -c 'a-zA-Z0-9' '_')
    local t0 t1
    t0=$(date +%s.%N)
    /usr/bin/time -f "%M" -o "$OUT/$tag.rss" "$FLOOR" map --dataset "$survey" --out "$OUT/$tag.fmap" \
        --poses-out "$OUT/$tag.tum" --report "$OUT/$tag.json" --quiet "${paper[@]}" "$@" 2> "$OUT/$tag.log"
    t1=$(date +%s.%N)
    local align eval
    align=$("$FLOOR" align --estimate "$OUT/$tag.tum" --truth "$data/survey-truth.tum" --json)
    eval=$("$FLOOR" eval "${paper[@]}" --map "$OUT/$tag.fmap" --dataset "$data/query" --align-poses "$OUT/$tag.tum" \
        --align-truth "$data/survey-truth.tum" --json --quiet 2>/dev/null)
    python3 - "$name" "$OUT/$tag.json" "$t0" "$t1" "$(cat "$OUT/$tag.rss")" "$(stat -c %s "$OUT/$tag.fmap")" <<PY
import json, sys
name, report, t0, t1, rss, size = sys.argv[1:7]
a = json.loads('''$align''')
e = json.loads('''$eval''')
r = json.load(open(report))
print(f"| {name} | {r['posed']} / {r['frames']} | {r['components']} | {r['sequential_pairs']} + {r['loop_closures']} | "
      f"{r['residual_rms_px']:.3f} | {a['rms_m']*1e3:.4f} | {a['max_m']*1e3:.4f} | {a['median_yaw_rad']*57.29578:.4f} | "
      f"{e['median_position_mm']:.4f} | {100*e['success_rate']:.1f} % | {e['map_images']} | {int(size)/e['map_images']/1024:.1f} | "
      f"{float(t1)-float(t0):.1f} | {int(rss)/1024:.0f} |")
PY
}

header() {
    echo
    echo "| run | frames posed | parts | sequential + loop pairs | residual RMS (px) | map RMS (mm) | map max (mm) | map median rotation (deg) | query median (mm) | query success | map images | KiB per image | floor map wall (s) | peak RSS (MiB) |"
    echo "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"
}

# 0.3 m x 0.3 m, lanes 5 cm apart, a frame every 1 cm, 200 random-pose queries.
D=$OUT/s03
[ -f "$D/survey/dataset.toml" ] || "$FLOOR" synth --out "$D" --area 0.3 --survey --queries 200 --seed 7 "${EFFECTS[@]}" --quiet > /dev/null
echo
echo "### 0.3 m x 0.3 m epoxy survey, half preset, capture effects, 200 random-pose queries"
header
survey_row "every frame a map image" "$D" "$D/survey" --keyframe-overlap 1
survey_row "keyframes, overlap below 0.8" "$D" "$D/survey" --keyframe-overlap 0.8
survey_row "default: keyframes, overlap below 0.6" "$D" "$D/survey"
survey_row "default keyframes, compressed keypoints (16-byte codes)" "$D" "$D/survey" --compress 16 --vote-dims 8
survey_row "default keyframes, landmark map (every posed frame merged)" "$D" "$D/survey" --landmarks-only
survey_row "every frame a map image, landmark map" "$D" "$D/survey" --keyframe-overlap 1 --landmarks-only
PAPER=1 survey_row "default keyframes, the paper's pipeline (--paper)" "$D" "$D/survey"

# A featureless strip across the lanes, with and without wheel odometry.
for w in 0.03 0.12; do
    [ "${STRIPS:-1}" = 1 ] || break
    D=$OUT/strip$w
    [ -f "$D/survey/dataset.toml" ] || "$FLOOR" synth --out "$D" --area 0.3 --survey --odometry --strip "0.12:$w" --queries 100 --seed 7 "${EFFECTS[@]}" --quiet > /dev/null
    if [ ! -d "$D/no-odometry/survey" ]; then
        mkdir -p "$D/no-odometry" && cp -r "$D/survey" "$D/no-odometry/" && rm "$D/no-odometry/survey/odometry.tum"
    fi
    echo
    echo "### 0.3 m survey with a featureless strip $w m wide across the lanes (x = 0.12 m), 100 queries"
    header
    survey_row "strip $w m, no odometry" "$D" "$D/no-odometry/survey"
    survey_row "strip $w m, wheel odometry" "$D" "$D/survey"
    PAPER=1 survey_row "strip $w m, wheel odometry, the paper's pipeline (--paper)" "$D" "$D/survey"
done

if [ "${LARGE:-0}" = 1 ]; then
    D=$OUT/s10
    [ -f "$D/survey/dataset.toml" ] || "$FLOOR" synth --out "$D" --area 1.0 --survey --queries 200 --seed 11 "${EFFECTS[@]}" --quiet > /dev/null
    echo
    echo "### 1 m x 1 m epoxy survey, half preset, capture effects, 200 random-pose queries"
    header
    survey_row "every frame a map image" "$D" "$D/survey" --keyframe-overlap 1
    survey_row "default: keyframes, overlap below 0.6" "$D" "$D/survey"
    survey_row "default keyframes, landmark map (every posed frame merged)" "$D" "$D/survey" --landmarks-only
    PAPER=1 survey_row "default keyframes, the paper's pipeline (--paper)" "$D" "$D/survey"
fi
