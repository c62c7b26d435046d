#!/usr/bin/env bash
# Reproduces the calibration figures of floor-cli/README.md ("Calibration") from a clean
# clone: the chessboard calibration's accuracy on rendered sessions, one `floor calibrate`
# run on rendered frames, and the scale check on rendered straight drives.
# Needs libopencv-dev, clang and libclang-dev. Writes only to /tmp/floor-calibration.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=/tmp/floor-calibration
rm -rf "$OUT" && mkdir -p "$OUT"
FLOOR="${CARGO_TARGET_DIR:-target}/debug/floor"

# 1. The lens, the mount and the scale from chessboard frames, 5 sessions per frame count.
cargo run -q -p floor-io --features opencv --example calibration_accuracy -- 5

# 2. The command itself on one rendered session (12 frames, read noise 0.01).
cargo build -q -p floor-cli --features opencv
cargo run -q -p floor-io --example calibration_frames -- "$OUT/session" 12 1
mkdir -p "$OUT/session/frames" && mv "$OUT"/session/cal_*.png "$OUT/session/frames/"
"$FLOOR" calibrate --images "$OUT/session/frames" --board 9x6 --square-mm 8 \
    --floor-frame "$OUT/session/floor.png"
echo "truth:"; cat "$OUT/session/truth.toml"

# 3. The scale check: straight 0.4 m drives (41 frames 1 cm apart, ideal half camera at
#    0.27 mm per pixel, sensor noise), their length from the truth file.
for seed in 1 2 3; do
    "$FLOOR" synth --out "$OUT/drive$seed" --half --survey --area 0.4x0.01 --lane 0.05 \
        --queries 0 --texture concrete --read-noise 0.01 --shot-noise 1e-4 --seed "$seed" --quiet
    length=$(awk '!/^#/ {n++; if (n == 1) {x0 = $2; y0 = $3} x = $2; y = $3}
        END {printf "%.6f", sqrt((x - x0)^2 + (y - y0)^2)}' "$OUT/drive$seed/survey-truth.tum")
    "$FLOOR" calibrate --check-scale "$OUT/drive$seed/survey" --length "$length"
done
# ... and one through a lens with a tilt (dataset.toml holds the true lens and mount).
"$FLOOR" synth --out "$OUT/drive-lens" --half --survey --area 0.4x0.01 --lane 0.05 \
    --queries 0 --texture concrete --read-noise 0.01 --shot-noise 1e-4 --seed 4 --quiet \
    --focal-px 485 --k1=-0.04 --roll-deg 1 --pitch-deg=-0.6
length=$(awk '!/^#/ {n++; if (n == 1) {x0 = $2; y0 = $3} x = $2; y = $3}
    END {printf "%.6f", sqrt((x - x0)^2 + (y - y0)^2)}' "$OUT/drive-lens/survey-truth.tum")
"$FLOOR" calibrate --check-scale "$OUT/drive-lens/survey" --length "$length"
