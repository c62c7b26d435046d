#!/usr/bin/env bash
# The paper's experiments, each table one pass of this script, for the paper's configuration
# and for our default side by side. Renders its own floors with `floor synth` (fixed seeds),
# trains the models it needs with floor-train, builds the maps with `floor map`, localizes with
# `floor eval --json`, and writes the tables (markdown and CSV) and their plots into OUT.
#
#   bash scripts/reproduce-paper.sh OUT            # the full run (see EVALUATION.md for its time)
#   bash scripts/reproduce-paper.sh OUT --small    # every table on small floors, a few minutes
#
# Re-running with the same OUT reuses what is there (floors, models, maps, eval results), so an
# interrupted run continues where it stopped; delete a file to redo its step.
#
# The floors: two training floors (epoxy seed 1, concrete seed 2, as floor-train's README) and
# an evaluation floor never trained on (epoxy seed 101) at the paper's mapping density (2232
# images per square metre), queried along the paper's test drive (a horizontal then a vertical
# zig-zag, `floor synth --query-path zigzag`). Half-resolution preset (404x304 px at 0.27 mm/px:
# the paper camera's footprint at half its pixels).
set -euo pipefail
cd "$(dirname "$0")/.."

OUT=${1:?usage: bash scripts/reproduce-paper.sh OUT [--small]}
SMALL=${2:-}
if [ -n "$SMALL" ] && [ "$SMALL" != --small ]; then
    echo "unknown option $SMALL (expected --small)" >&2
    exit 2
fi
mkdir -p "$OUT"/{data,models,maps,runs,tables,plots}

if [ -n "$SMALL" ]; then
    TRAIN_AREA=0.15 TRAIN_QUERIES=200 TRAIN_ANCHORS=0..100 VAL_QUERIES=100..150
    EVAL_AREA=0.2 EVAL_QUERIES=30 SHORT_QUERIES=10
    NODES=(64 256) CL_NODES=(256) KS=(3 15) RADII=(5 32)
    PAPER_EPOCHS=(--epochs 12 --patience 4 --time-limit 60)
    OURS_EPOCHS=(--epochs 10 --patience 4 --time-limit 60)
else
    TRAIN_AREA=0.3 TRAIN_QUERIES=600 TRAIN_ANCHORS=0..300 VAL_QUERIES=300..400
    EVAL_AREA=1.0 EVAL_QUERIES=500 SHORT_QUERIES=50
    NODES=(16 32 64 128 192 256 320 512) CL_NODES=(64 128 192 256) KS=(3 5 7 9 11 15 19)
    RADII=(5 15 25 32 50)
    PAPER_EPOCHS=(--epochs 1000 --patience 60 --time-limit 900)
    OURS_EPOCHS=(--epochs 28 --patience 8 --time-limit 840)
fi

# The binaries are copied into OUT/bin on the first run, so that a resumed run uses the same
# ones (and OUT/commit names the commit they were built from); delete OUT/bin to rebuild.
# FLOOR_BIN_DIR=DIR takes them from a build already made (CI: the test step's target/debug)
# instead of a release build; its timings are then not the release figures.
if [ ! -x "$OUT/bin/floor" ] || [ ! -x "$OUT/bin/examples/eval" ]; then
    built=${FLOOR_BIN_DIR:-}
    if [ -z "$built" ]; then
        cargo build --release -q -p floor-cli --bin floor --example plot_sweep
        cargo build --release -q -p floor-train --example eval
        built=${CARGO_TARGET_DIR:-target}/release
    fi
    mkdir -p "$OUT/bin/examples"
    cp "$built/examples/eval" "$built/examples/plot_sweep" "$OUT/bin/examples/"
    cp "$built/floor" "$OUT/bin/floor"
    echo "$(git rev-parse --short HEAD)$(git diff --quiet HEAD -- . ':!scripts' || echo ' (with local changes)')" \
        >"$OUT/commit"
fi
BIN=$OUT/bin
FLOOR=$BIN/floor
started=$(date +%s)
log() { printf '[%4ds] %s\n' $(($(date +%s) - started)) "$*" >&2; }

# The paper's configuration (EVALUATION.md, "The paper reproduced"): pixel-distance edges,
# three ReLU GCN layers 128 -> 64 -> 32 -> 16, SimGNN attention pooling, softmax output, the
# contrastive loss on map-image pairs with the easy -> medium -> hard curriculum; margin 0.3
# and step 3e-3 chosen for the softmax's output range by a sweep, trained while validation
# recall improves (patience 60 epochs).
PAPER_TRAIN=(--edge distance --pooling attention --output softmax --widths 64,32,16
    --activation relu --loss contrastive --margin 0.3 --lr 3e-3 --train-queries 0..0)
# Our default model's command (models/default.json), in parts for Table 7's variants.
OURS_COMMON=(--activation identity --rotate 0.5 --lr 3e-4 --train-queries "$TRAIN_ANCHORS")
OURS_LOSS=(--loss triplet --mine 4 --best-positive --negative-overlap 0.25)
OURS_TRAIN=("${OURS_COMMON[@]}" --widths 64 "${OURS_LOSS[@]}")

log "floors"
D=$OUT/data
[ -f "$D/epoxy/query/dataset.toml" ] || "$FLOOR" synth --out "$D/epoxy" --half --area "$TRAIN_AREA" \
    --texture epoxy --seed 1 --queries "$TRAIN_QUERIES" --quiet
[ -f "$D/concrete/query/dataset.toml" ] || "$FLOOR" synth --out "$D/concrete" --half --area "$TRAIN_AREA" \
    --texture concrete --seed 2 --queries "$TRAIN_QUERIES" --quiet
[ -f "$D/asphalt/query/dataset.toml" ] || "$FLOOR" synth --out "$D/asphalt" --half --area "$TRAIN_AREA" \
    --texture asphalt --seed 3 --queries "$TRAIN_QUERIES" --quiet
[ -f "$D/eval/query/dataset.toml" ] || "$FLOOR" synth --out "$D/eval" --half --area "$EVAL_AREA" \
    --texture epoxy --seed 101 --queries "$EVAL_QUERIES" --query-path zigzag \
    --read-noise 0.004 --defocus-px 0.3 --quiet
[ -f "$D/eval-short/query/dataset.toml" ] || "$FLOOR" synth --out "$D/eval-short" --half \
    --area "$EVAL_AREA" --texture epoxy --seed 101 --queries "$SHORT_QUERIES" --query-path zigzag \
    --read-noise 0.004 --defocus-px 0.3 --quiet

# train NAME ARGS...: a model into models/NAME.fgcn (and its log), unless it is there.
train() {
    local name=$1
    shift
    [ -f "$OUT/models/$name.fgcn" ] && return 0
    log "training $name"
    local t0
    t0=$(date +%s)
    "$BIN/floor" train --data "$D/epoxy" "$D/concrete" --cache "$D/cache" \
        --val-queries "$VAL_QUERIES" --quiet "$@" --out "$OUT/models/$name.fgcn" \
        --log "$OUT/models/$name.json" >"$OUT/models/$name.log" 2>&1
    echo "$(($(date +%s) - t0))" >"$OUT/models/$name.seconds"
}

# map NAME NODES MODEL [ARGS...]: the evaluation floor's map with this model, unless it is there.
map() {
    local name=$1 nodes=$2 model=$3
    shift 3
    [ -f "$OUT/maps/$name.fmap" ] && return 0
    log "map $name"
    "$FLOOR" map --dataset "$D/eval/map" --nodes "$nodes" --model "$model" "$@" \
        --out "$OUT/maps/$name.fmap" --quiet 2>"$OUT/maps/$name.log"
}

# ev NAME MAP ARGS...: `floor eval --json` of the evaluation floor's queries (or another
# `--dataset` given in ARGS), unless done.
ev() {
    local name=$1 map=$2
    shift 2
    [ -f "$OUT/runs/$name.json" ] && return 0
    log "eval $name"
    local dataset=(--dataset "$D/eval/query")
    [[ " $* " == *" --dataset "* ]] && dataset=()
    "$FLOOR" eval --map "$OUT/maps/$map.fmap" "${dataset[@]}" --json --quiet "$@" \
        >"$OUT/runs/$name.json.partial"
    mv "$OUT/runs/$name.json.partial" "$OUT/runs/$name.json"
}

# The tables that need no training come first (the committed models), then the training
# sweeps, so that a run stopped early has the main tables.
# Table 4: neighbours k with runtime (N = 256, committed models), and the paper's baseline.
map "paper256-map256" 256 models/paper.fgcn
map "default-map256" 256 models/default.fgcn
for k in "${KS[@]}"; do
    ev "k-paper-k$k" "paper256-map256" --paper --model models/paper.fgcn --k "$k"
    ev "k-ours-k$k" "default-map256" --k "$k"
    ev "k-oursknn-k$k" "default-map256" --k "$k" --retrieval embedding --rerank 0
done
# The baseline compares the frame with every map image (seconds per frame on a 1 m^2 map):
# it runs on the short query set, the same drive with fewer frames.
ev "baseline-k3" "default-map256" --baseline --k 3 --dataset "$D/eval-short/query"
ev "baseline-ours-k3" "default-map256" --k 3 --dataset "$D/eval-short/query"

# Table 5: the paper pipeline's DBSCAN radius (its paper gives none); also its pose stage
# behind our model's retrieval (the same pipeline with models/default.fgcn), which separates
# what the pose stage costs from what the retrieval costs.
for r in "${RADII[@]}"; do
    for k in 3 15; do
        ev "radius-paper-r$r-k$k" "paper256-map256" --paper --model models/paper.fgcn --k "$k" \
            --cluster-mm "$r"
        ev "radius-ourmodel-r$r-k$k" "default-map256" --paper --model models/default.fgcn \
            --k "$k" --cluster-mm "$r"
    done
done

# Table 6: our defaults, one change per row (N = 256, k = 3, the committed default model).
ev "ours-default" "default-map256"
ev "ours-knn" "default-map256" --retrieval embedding --rerank 0
ev "ours-knn-rerank" "default-map256" --retrieval embedding
ev "ours-voting-norerank" "default-map256" --retrieval voting --rerank 0
for e in rigid similarity homography; do
    ev "ours-$e" "default-map256" --estimator "$e"
done
ev "ours-neighbour-positions" "default-map256" --position paper
map "default-map256-fast" 256 models/default.fgcn --fast
ev "ours-fast" "default-map256-fast" --fast
# The SIFT mode the model is trained on: our command on upsampled-SIFT features, used with
# the upsampled map and queries, against the committed (fast-SIFT) model with them.
train "ours-n256-upsampled" "${OURS_TRAIN[@]}" --nodes 256 --sift upsampled "${OURS_EPOCHS[@]}"
map "ours-upsampled-map256" 256 "$OUT/models/ours-n256-upsampled.fgcn"
ev "ours-knn-upsampled-model" "ours-upsampled-map256" --model "$OUT/models/ours-n256-upsampled.fgcn" \
    --retrieval embedding --rerank 0
ev "ours-knn-fast-model-fast" "default-map256-fast" --fast --retrieval embedding --rerank 0

# Table 3: the map's node count, the GCN trained at 256 (the committed models, as the paper
# used its 256-node model); k = 15 for the paper's pipeline as in its table.
for n in "${NODES[@]}"; do
    map "paper256-map$n" "$n" models/paper.fgcn
    map "default-map$n" "$n" models/default.fgcn
    ev "mapnodes-paper-n$n" "paper256-map$n" --paper --model models/paper.fgcn --k 15
    ev "mapnodes-ours-n$n" "default-map$n" --k 3
done

# Table 1: the node count the GCN is trained (and mapped, and queried) at, trained without the
# curriculum (the paper's first table; its second adds the curriculum); k = 15 as the paper.
# Ours: our default command at each N (its own curriculum, then mined negatives).
for n in "${NODES[@]}"; do
    train "paper-n$n-nocl" "${PAPER_TRAIN[@]}" --nodes "$n" --no-curriculum "${PAPER_EPOCHS[@]}"
    train "ours-n$n" "${OURS_TRAIN[@]}" --nodes "$n" "${OURS_EPOCHS[@]}"
    map "paper-n$n-nocl" "$n" "$OUT/models/paper-n$n-nocl.fgcn"
    map "ours-n$n" "$n" "$OUT/models/ours-n$n.fgcn"
    ev "nodes-paper-n$n" "paper-n$n-nocl" --paper --model "$OUT/models/paper-n$n-nocl.fgcn" --k 15
    ev "nodes-ours-n$n" "ours-n$n" --model "$OUT/models/ours-n$n.fgcn" --k 3
    ev "nodes-oursknn-n$n" "ours-n$n" --model "$OUT/models/ours-n$n.fgcn" --k 3 \
        --retrieval embedding --rerank 0
done

# Table 2: with the curriculum (easy -> medium -> hard), the same contrastive loss, no mining.
for n in "${CL_NODES[@]}"; do
    train "paper-n$n" "${PAPER_TRAIN[@]}" --nodes "$n" "${PAPER_EPOCHS[@]}"
    map "paper-n$n" "$n" "$OUT/models/paper-n$n.fgcn"
    ev "cl-paper-n$n" "paper-n$n" --paper --model "$OUT/models/paper-n$n.fgcn" --k 15
done
# Ours without its curriculum (the level drawn per anchor, mining every epoch).
train "ours-n256-nocl" "${OURS_TRAIN[@]}" --nodes 256 --no-curriculum "${OURS_EPOCHS[@]}"
map "ours-n256-nocl" 256 "$OUT/models/ours-n256-nocl.fgcn"
ev "cl-ours-n256-nocl" "ours-n256-nocl" --model "$OUT/models/ours-n256-nocl.fgcn" --k 3 \
    --retrieval embedding --rerank 0
ev "cl-ours-n256" "ours-n256" --model "$OUT/models/ours-n256.fgcn" --k 3 \
    --retrieval embedding --rerank 0

# Table 7: our encoder's choices against the paper's, one change from our default command per
# row, as retrieval recall on held-out queries of the training floors and of a floor kind never
# trained on (asphalt), with floor-train's `eval` (the same relevance as `floor eval`).
HELD_OUT=$([ -n "$SMALL" ] && echo 150..200 || echo 400..600)
train "ours-n256-edge-distance" "${OURS_TRAIN[@]}" --nodes 256 "${OURS_EPOCHS[@]}" --edge distance
train "ours-n256-edge-knn" "${OURS_TRAIN[@]}" --nodes 256 "${OURS_EPOCHS[@]}" --edge knn
train "ours-n256-softmax" "${OURS_TRAIN[@]}" --nodes 256 "${OURS_EPOCHS[@]}" --output softmax
train "ours-n256-attention" "${OURS_TRAIN[@]}" --nodes 256 "${OURS_EPOCHS[@]}" --pooling attention
train "ours-n256-three-layers" "${OURS_COMMON[@]}" "${OURS_LOSS[@]}" --widths 64,64,64 --nodes 256 \
    "${OURS_EPOCHS[@]}"
train "ours-n256-contrastive" "${OURS_COMMON[@]}" --widths 64 --loss contrastive --nodes 256 \
    "${OURS_EPOCHS[@]}"
if [ ! -f "$OUT/runs/recall.md" ]; then
    log "retrieval recall of the encoder variants"
    models=("$OUT/models/ours-n256.fgcn")
    for v in edge-distance edge-knn softmax attention three-layers contrastive; do
        models+=("$OUT/models/ours-n256-$v.fgcn")
    done
    models+=("$OUT/models/paper-n256.fgcn" models/default.fgcn models/paper.fgcn)
    "$BIN/examples/eval" --data "$D/epoxy" "$D/concrete" "$D/asphalt" --queries "$HELD_OUT" \
        --cache "$D/cache" --mean-sift --model "${models[@]}" >"$OUT/runs/recall.md.partial"
    mv "$OUT/runs/recall.md.partial" "$OUT/runs/recall.md"
fi

log "tables"
# Exits non-zero when a table has a cell without its run.
python3 scripts/paper-tables.py "$OUT" >"$OUT/tables/README.md"

# Plots: each sweep as the paper draws it (errors on a log axis: ours and the paper's differ
# by orders of magnitude).
plot() { # table x y x-label title [plot_sweep options]
    local table=$1 x=$2 y=$3 xl=$4 title=$5
    shift 5
    "$BIN/examples/plot_sweep" --table "$OUT/tables/$table.csv" --x "$x" --y "$y" --series config \
        --x-label "$xl" --title "$title" --out "$OUT/plots/$table-$y.svg" "$@" 2>>"$OUT/plots/log"
}
for t in "nodes|graph nodes N (trained, mapped and queried)|Node count used in training" \
    "map_nodes|graph nodes N of the map (GCN trained at 256)|Node count of the map" \
    "neighbours|neighbours k|Neighbours used for the pose"; do
    IFS='|' read -r table xl title <<<"$t"
    x=nodes
    [ "$table" = neighbours ] && x=k
    plot "$table" "$x" median_position_mm "$xl" "$title" --log-y --y-label "median position error (mm)"
    plot "$table" "$x" median_rotation_deg "$xl" "$title" --log-y --y-label "median rotation error (deg)"
    plot "$table" "$x" failure_percent "$xl" "$title" --y-label "failed frames (%)"
done
plot neighbours k graph_to_pose_ms "neighbours k" "Runtime against k" --log-y \
    --y-label "graph -> pose median (ms)"
log "done: $OUT/tables/README.md, plots in $OUT/plots"
cat "$OUT/tables/README.md"
