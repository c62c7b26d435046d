#!/usr/bin/env bash
# ROS 2 round trip between two local processes over DDS on 127.0.0.1: `floor node` localizes
# the frames another process publishes as sensor_msgs/Image, and that process receives every
# /floor/pose, one frame at a time, measuring publish -> fix received.
#
#   bash scripts/ros2-roundtrip.sh [OUT] [FRAMES]
#
# Uses the 808x608 trajectory set of scripts/tracking.sh (rendered when OUT has none) and its
# first FRAMES (default 1000) query frames, checked against their ground truth.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-/tmp/floor-tracking}
FRAMES=${2:-1000}
DOMAIN=${DOMAIN:-97}
cargo build --release -p floor-cli --example ros2_replay
FLOOR=target/release/floor
mkdir -p "$OUT"
if [ ! -f "$OUT/m.fmap" ]; then
    "$FLOOR" synth --out "$OUT/set" --area 0.3 --queries 1000 --query-path trajectory --seed 7
    "$FLOOR" map --dataset "$OUT/set/map" --out "$OUT/m.fmap" --fast --quiet
fi
SEQ="$OUT/roundtrip-frames"
rm -rf "$SEQ" && mkdir -p "$SEQ"
ls "$OUT/set/query/images/"*.png | sort | head -n "$FRAMES" | while read -r f; do ln -s "$(realpath "$f")" "$SEQ/"; done
head -n "$FRAMES" "$OUT/set/query/groundtruth.tum" > "$OUT/roundtrip-truth.tum"
"$FLOOR" node --map "$OUT/m.fmap" --camera "$OUT/set/query/dataset.toml" --fast --domain "$DOMAIN" \
    > "$OUT/node.log" 2>&1 &
NODE=$!
# A background job of a script ignores SIGINT: stop the node with SIGTERM.
trap 'kill $NODE 2>/dev/null || true; wait $NODE 2>/dev/null || true' EXIT
target/release/examples/ros2_replay --images "$SEQ" --domain "$DOMAIN" --rate 60 \
    --truth "$OUT/roundtrip-truth.tum"
