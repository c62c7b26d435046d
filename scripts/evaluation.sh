#!/usr/bin/env bash
# Regenerates the localization tables of EVALUATION.md with the `floor` command: on a floor
# kind the default model was trained on and on one it never saw, the map node-count sweep,
# the neighbour sweep with runtime, the paper's position mode and estimator, and the
# baseline. Prints markdown to stdout; data goes to OUT (default /tmp/floor-eval).
#
#   bash scripts/evaluation.sh [OUT] [AREA_M] [QUERIES]
#   MODELS="a.fgcn b.fgcn" adds one row per weights file (a map is built with each).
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
        "$FLOOR" eval --dataset "$data/query" --quiet "$@" | grep '^| embedding kNN\|^| embedding IVF\|^| feature voting\|^| baseline' | sed "s/^| [^|]* |/| $name |/"
    }
    knn=(--retrieval embedding --rerank 0)
    for n in 16 32 64 128 256 512; do
        row "N = $n, k = 3, default (voting by the 64 strongest nodes, top 4 re-ranked)" --map "$data/map$n.fmap" --k 3
        row "N = $n, k = 3, embedding kNN (paper's retrieval)" --map "$data/map$n.fmap" --k 3 "${knn[@]}"
    done
    for k in 5 7 11 15 19; do
        row "N = 256, k = $k, embedding kNN" --map "$data/map256.fmap" --k "$k" "${knn[@]}"
    done
    row "N = 256, k = 3, default, paper positions" --map "$data/map256.fmap" --k 3 --position paper
    row "N = 256, k = 3, default, homography (paper)" --map "$data/map256.fmap" --k 3 --estimator homography
    row "N = 256, k = 3, embedding kNN, paper positions + homography (the paper's pipeline)" --map "$data/map256.fmap" --k 3 --position paper --estimator homography "${knn[@]}"
    row "N = 256, k = 3, default, fast SIFT queries on the upsampled map" --map "$data/map256.fmap" --k 3 --fast
    [ -f "$data/map256-fast.fmap" ] || "$FLOOR" map --dataset "$data/map" --fast --out "$data/map256-fast.fmap" --quiet 2>/dev/null
    row "N = 256, k = 3, default, fast SIFT map and queries" --map "$data/map256-fast.fmap" --k 3 --fast
    row "baseline (paper), N = 256, k = 3" --map "$data/map256.fmap" --k 3 --baseline
    # Models trained with other options (floor-train sweeps): one map each, embedding kNN.
    for m in ${MODELS:-}; do
        name=$(basename "$m" .fgcn)
        # The map is built at the node count the model was trained at.
        nodes=$("$FLOOR" model show "$m" | sed -n 's/^trained nodes *//p')
        [ -f "$data/model-$name.fmap" ] || "$FLOOR" map --dataset "$data/map" --model "$m" --nodes "${nodes:-256}" --out "$data/model-$name.fmap" --quiet 2>/dev/null
        row "model $name (N = ${nodes:-256}), k = 3, embedding kNN" --map "$data/model-$name.fmap" --model "$m" --k 3 "${knn[@]}"
    done
    echo
    echo "Quantized map codes against exact f32 search (default model, N = 256, same query embeddings):"
    echo
    "$FLOOR" eval --dataset "$data/query" --map "$data/map256.fmap" --quiet --index-recall "${knn[@]}" | sed -n '/^| embedding index/,$p'
done

# Speed at the paper's camera (808x608 at 0.135 mm/px, fast SIFT) and the baseline ratio on
# a map at the paper's size (1 m^2 at 2232 images per m^2, half preset). Latencies are wall
# times on one core: run on an otherwise idle machine.
echo
echo "### Speed: image -> pose at 808x608, and the baseline on a 2209-image map"
echo
full="$OUT/full-$UNSEEN"
[ -d "$full/map" ] || "$FLOOR" synth --out "$full" --area 0.15 --texture "$UNSEEN" --queries 40 --seed 102 --quiet
[ -f "$full/floor.fmap" ] || "$FLOOR" map --dataset "$full/map" --out "$full/floor.fmap" --quiet 2>/dev/null
[ -f "$full/floor-fast.fmap" ] || "$FLOOR" map --dataset "$full/map" --fast --out "$full/floor-fast.fmap" --quiet 2>/dev/null
"$FLOOR" bench --map "$full/floor.fmap" --fast-map "$full/floor-fast.fmap" --dataset "$full/query"
echo
big="$OUT/big-$UNSEEN"
[ -d "$big/map" ] || "$FLOOR" synth --out "$big" --half --area 1.0 --texture "$UNSEEN" --queries "${BIG_QUERIES:-30}" --seed 103 --quiet
[ -f "$big/floor.fmap" ] || "$FLOOR" map --dataset "$big/map" --out "$big/floor.fmap" --quiet 2>/dev/null
[ -f "$big/floor-fast.fmap" ] || "$FLOOR" map --dataset "$big/map" --fast --out "$big/floor-fast.fmap" --quiet 2>/dev/null
"$FLOOR" bench --map "$big/floor.fmap" --fast-map "$big/floor-fast.fmap" --dataset "$big/query"
echo
echo "Load at the end: $(cut -d' ' -f1-3 /proc/loadavg)"
