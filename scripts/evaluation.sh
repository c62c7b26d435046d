#!/usr/bin/env bash
# Regenerates the localization tables of EVALUATION.md with the `floor` command: on a floor
# kind the default model was trained on and on one it never saw, the map node-count sweep,
# the neighbour sweep with runtime, the paper's position mode and estimator, and the
# baseline. Prints markdown to stdout; data goes to OUT (default /tmp/floor-eval).
#
#   bash scripts/evaluation.sh [OUT] [AREA_M] [QUERIES]
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-/tmp/floor-eval}
AREA=${2:-0.3}
QUERIES=${3:-200}
cargo build --release -q -p floor-cli
FLOOR=${CARGO_TARGET_DIR:-target}/release/floor
SEEN=${SEEN:-epoxy}
UNSEEN=${UNSEEN:-asphalt}

echo "Machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs); load $(cut -d' ' -f1-3 /proc/loadavg)"
echo "Command: bash scripts/evaluation.sh $OUT $AREA $QUERIES ($(date -u +%F))"
for kind in "$SEEN" "$UNSEEN"; do
    data="$OUT/$kind"
    # Seed 101: a floor that is not any training floor, even of a seen kind.
    [ -d "$data/map" ] || "$FLOOR" synth --out "$data" --half --area "$AREA" --texture "$kind" \
        --queries "$QUERIES" --seed 101 --read-noise 0.004 --defocus-px 0.3 --quiet
    echo
    echo "### $kind floor ($([ "$kind" = "$SEEN" ] && echo "kind seen in training" || echo "kind never seen in training")), ${AREA} m square, half preset, $QUERIES random-pose queries"
    echo
    for n in 16 32 64 128 256 512; do
        [ -f "$data/map$n.fmap" ] || "$FLOOR" map --dataset "$data/map" --nodes "$n" --out "$data/map$n.fmap" --quiet 2>/dev/null
    done
    echo "| run | median position (mm) | p95 (mm) | median rotation (deg) | failed | under 5 mm | recall@k | graph -> pose median / p95 (ms) | image -> pose median (ms) |"
    echo "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"
    row() { # name, then eval options
        local name=$1; shift
        "$FLOOR" eval --dataset "$data/query" --quiet "$@" | grep '^| ours\|^| baseline' | sed "s/^| [^|]* |/| $name |/"
    }
    for n in 16 32 64 128 256 512; do
        row "N = $n, k = 3" --map "$data/map$n.fmap" --k 3
    done
    for k in 5 7 11 15 19; do
        row "N = 256, k = $k" --map "$data/map256.fmap" --k "$k"
    done
    row "N = 256, k = 3, paper positions" --map "$data/map256.fmap" --k 3 --position paper
    row "N = 256, k = 3, homography (paper)" --map "$data/map256.fmap" --k 3 --estimator homography
    row "N = 256, k = 3, paper positions + homography" --map "$data/map256.fmap" --k 3 --position paper --estimator homography
    row "N = 256, k = 3, fast SIFT" --map "$data/map256.fmap" --k 3 --fast
    row "baseline (paper), N = 256, k = 3" --map "$data/map256.fmap" --k 3 --baseline
done
