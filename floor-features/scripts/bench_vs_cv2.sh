#!/usr/bin/env bash
# Our SIFT and OpenCV's, single thread, nfeatures 256, at 808x608 and 404x304, in one run:
# the criterion bench (wall time), profile_stages (wall and on-CPU time, which leaves out the
# waiting of a loaded machine) and cv2 on the same images. Run from the workspace root.
#   pip install opencv-python-headless numpy
#   bash floor-features/scripts/bench_vs_cv2.sh [DIR]
set -euo pipefail
DIR=${1:-target/floor-features-pairs}
uptime
cargo run -q --release -p floor-features --example sift_quality -- gen "$DIR"
cargo bench -q -p floor-features --bench sift 2>&1 | grep -E 'time:|^sift/'
for args in "fast 256 60 808 608" "up 256 30 808 608" "fast 256 100 404 304" "up 256 60 404 304"; do
    # shellcheck disable=SC2086
    cargo run -q --release -p floor-features --example profile_stages -- $args
done
python3 floor-features/scripts/cv2_eval.py "$DIR" --reps 60
uptime
