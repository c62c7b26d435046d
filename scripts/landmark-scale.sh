#!/usr/bin/env bash
# The landmark map at scale (issue 22): synthetic landmark floors of 1 to 1 000 m^2 drawn
# with statistics measured on a rendered floor (floor-scale), each generated, then localized
# kidnapped and tracked on one core. Prints markdown to stdout; maps go to OUT (default
# /tmp/floor-scale) and are deleted after their row unless KEEP=1.
#
#   bash scripts/landmark-scale.sh [OUT]             the benchmark, from the committed statistics
#   bash scripts/landmark-scale.sh calibrate [OUT]   re-measures floor-scale/data/epoxy-stats.json
#                                                    on the rendered 1 m^2 epoxy floor of
#                                                    scripts/landmarks.sh (same seed)
#   AREAS="1 100 1000", QUERIES=200, CORE=1 (the core taskset pins to), SEED=1,
#   BENCH_ARGS="--neighbours 2 ..." passed to every `floor-scale bench`, CONFIGS (lines of
#   "name|bench arguments", see below), KEEP=1 keeps the maps (and reuses them on a rerun).
set -euo pipefail
cd "$(dirname "$0")/.."
TARGET=${CARGO_TARGET_DIR:-target}
STATS=floor-scale/data/epoxy-stats.json

if [ "${1:-}" = calibrate ]; then
    OUT=${2:-/tmp/floor-scale}
    cargo build --release -q -p floor-cli -p floor-scale
    mkdir -p "$OUT"
    E=$OUT/epoxy
    [ -d "$E/query" ] || "$TARGET/release/floor" synth --out "$E" --area 1 --queries 200 --seed 3 --quiet
    [ -f "$E/landmarks.fmap" ] || "$TARGET/release/floor" map --dataset "$E/map" --out "$E/landmarks.fmap" \
        --landmarks-only --quiet
    "$TARGET/release/floor-scale" calibrate --map "$E/landmarks.fmap" --dataset "$E/query" --out "$STATS"
    exit 0
fi

OUT=${1:-/tmp/floor-scale}
AREAS=${AREAS:-1 100 1000}
QUERIES=${QUERIES:-200}
CORE=${CORE:-1}
SEED=${SEED:-1}
BENCH_ARGS=${BENCH_ARGS:-}
cargo build --release -q -p floor-scale
BIN=$TARGET/release/floor-scale
mkdir -p "$OUT"

echo "Machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs); load $(cut -d' ' -f1-3 /proc/loadavg)"
echo "Commit $(git rev-parse --short HEAD); command: AREAS=\"$AREAS\" QUERIES=$QUERIES CORE=$CORE BENCH_ARGS=\"$BENCH_ARGS\" bash scripts/landmark-scale.sh $OUT ($(date -u +%F))"
echo
# Each map is benchmarked with each configuration, one after the other in this run: the
# global search before issue 22's scale work (the exhaustive consensus over every voter) and
# the default (the cell vote with the early stop).
CONFIGS=${CONFIGS:-"exhaustive, every voter|--consensus exhaustive --stop-at 0
default (cell vote, early stop)|"}
echo "| area (m^2) | landmarks | file (MB) | MB/m^2 | generate (s) | generate peak RSS (MB) | search | kidnapped success (< 5 mm) | placed | median error (mm) | kidnapped median (ms) | kidnapped p95 (ms) | voters with a landmark | ... found by the lookup | tracked success | tracked median (ms) | tracked p95 (ms) | bench peak RSS (MB) |"
echo "| ---: | ---: | ---: | ---: | ---: | ---: | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"
for A in $AREAS; do
    M=$OUT/floor-$A.fmap
    if ! [ -f "$M" ] || ! [ -s "$OUT/generate-$A.json" ]; then
        /usr/bin/time -v taskset -c "$CORE" "$BIN" generate --stats "$STATS" --area "$A" --seed "$SEED" \
            --out "$M" >"$OUT/generate-$A.json" 2>"$OUT/generate-$A.time"
    fi
    k=0
    while IFS='|' read -r NAME ARGS; do
        k=$((k + 1))
        # shellcheck disable=SC2086
        /usr/bin/time -v taskset -c "$CORE" "$BIN" bench --stats "$STATS" --map "$M" --queries "$QUERIES" \
            --seed "$((SEED + 1))" --frames-out "$OUT/frames-$A-$k.jsonl" $ARGS $BENCH_ARGS \
            >"$OUT/bench-$A-$k.json" 2>"$OUT/bench-$A-$k.time"
        python3 - "$OUT" "$A" "$k" "$NAME" <<'PY'
import json, re, sys
out, a, k, name = sys.argv[1:5]
g = json.load(open(f"{out}/generate-{a}.json"))
b = json.load(open(f"{out}/bench-{a}-{k}.json"))
def rss(path):
    return int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", open(path).read()).group(1)) / 1024
s = b["summary"]
print(f"| {a} | {g['landmarks']} | {g['bytes'] / 1e6:.1f} | {g['mb_per_m2']:.3f} | {g['generate_s']:.1f} "
      f"| {rss(f'{out}/generate-{a}.time'):.0f} | {name} | {100 * s['locate_success']:.1f} % | {100 * s['locate_placed']:.1f} % "
      f"| {s['locate_median_mm']:.4f} | {s['locate_median_ms']:.2f} | {s['locate_p95_ms']:.2f} "
      f"| {s['voters_with_landmark']:.1f} | {s['voters_found']:.1f} | {100 * s['track_success']:.1f} % "
      f"| {s['track_median_ms']:.3f} | {s['track_p95_ms']:.3f} | {rss(f'{out}/bench-{a}-{k}.time'):.0f} |")
PY
    done <<<"$CONFIGS"
    [ "${KEEP:-0}" = 1 ] || rm -f "$M"
done
