#!/usr/bin/env bash
# `floor run --realtime` on a 60 Hz video, on one core: frames dropped and the latency from a
# frame's arrival to its pose written.
#
#   bash scripts/realtime.sh [OUT] [FPS]
#
# Renders a smooth 1000-frame trajectory at the paper's 808x608 (the set scripts/tracking.sh
# uses, shared when OUT is the same), maps it in fast mode, writes the query frames into an
# MJPG video at FPS (default 60) with OpenCV, then plays the video through `floor run --video
# --realtime` pinned to one core (`taskset -c 0`: decoding and localization share it), and
# once more without `--realtime` (every frame, as fast as it goes) as the baseline of the same
# run. Needs OpenCV (`apt-get install libopencv-dev clang libclang-dev`).
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-/tmp/floor-tracking}
FPS=${2:-60}
cargo build --release -p floor-cli --features opencv
cargo build --release -p floor-io --features opencv --example images_to_video
FLOOR=target/release/floor
mkdir -p "$OUT"
if [ ! -f "$OUT/m.fmap" ]; then
    "$FLOOR" synth --out "$OUT/set" --area 0.3 --queries 1000 --query-path trajectory --seed 7
    "$FLOOR" map --dataset "$OUT/set/map" --out "$OUT/m.fmap" --fast --quiet
fi
VIDEO="$OUT/query-${FPS}hz.avi"
[ -f "$VIDEO" ] || target/release/examples/images_to_video "$OUT/set/query/images/*.png" "$VIDEO" "$FPS"
echo "| run | frames localized | dropped | image -> pose median ms | p99 | frame to pose written median ms | p99 |"
echo "|---|---:|---:|---:|---:|---:|---:|"
for mode in realtime every-frame; do
    flag=$([ $mode = realtime ] && echo --realtime || true)
    # shellcheck disable=SC2086
    taskset -c 0 "$FLOOR" run --map "$OUT/m.fmap" --video "$VIDEO" --camera "$OUT/set/query/dataset.toml" \
        --fast $flag --out "$OUT/run-video-$mode" 2> "$OUT/run-video-$mode.log"
    tail -n 1 "$OUT/run-video-$mode.log" | python3 -c '
import re, sys
mode, line = sys.argv[1], sys.stdin.read()
n = re.search(r"of (\d+) frames placed", line).group(1)
d = re.search(r"(\d+) dropped", line).group(1)
ip = re.search(r"image -> pose median ([\d.]+) ms, p99 ([\d.]+) ms", line).groups()
fw = re.search(r"frame to pose written median ([\d.]+) ms, p99 ([\d.]+) ms", line).groups()
print(f"| {mode} | {n} | {d} | {ip[0]} | {ip[1]} | {fw[0]} | {fw[1]} |")
' "$mode"
done
