#!/usr/bin/env bash
# The landmark map against the image map (issue 22), side by side on the same frames: the map
# `floor map` writes by default (every image with its keypoints) and `floor map
# --landmarks-only` (one landmark per floor feature seen by several images), their size per
# square metre, kidnapped relocalization (`floor eval`) and tracking (`floor run` on a
# trajectory). Prints markdown to stdout; data goes to OUT (default /tmp/floor-landmarks).
#
#   bash scripts/landmarks.sh [OUT]
#   AREA=1 (side of the mapped square, metres), QUERIES=200, FLOOR=path uses that binary.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-/tmp/floor-landmarks}
AREA=${AREA:-1}
QUERIES=${QUERIES:-200}
if [ -z "${FLOOR:-}" ]; then
    cargo build --release -q -p floor-cli
    FLOOR=${CARGO_TARGET_DIR:-target}/release/floor
fi
mkdir -p "$OUT"

echo "Machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs); load $(cut -d' ' -f1-3 /proc/loadavg)"
echo "Commit $(git rev-parse --short HEAD); command: AREA=$AREA QUERIES=$QUERIES bash scripts/landmarks.sh $OUT ($(date -u +%F))"
echo

# Both maps of dataset $1/map, then each evaluated on $1/query: one table row each.
# $2 names the scenario.
evaluate() {
    local dir=$1 name=$2
    [ -f "$dir/images.fmap" ] || "$FLOOR" map --dataset "$dir/map" --out "$dir/images.fmap" --quiet 2>"$dir/images.log"
    [ -f "$dir/landmarks.fmap" ] || "$FLOOR" map --dataset "$dir/map" --out "$dir/landmarks.fmap" --landmarks-only --quiet 2>"$dir/landmarks.log"
    for kind in images landmarks; do
        "$FLOOR" eval --map "$dir/$kind.fmap" --dataset "$dir/query" --json --quiet >"$dir/$kind.json"
    done
    python3 - "$dir" "$name" <<'PY'
import json, os, re, sys
d, name = sys.argv[1], sys.argv[2]
# Mapped area: the bounding box of the map images' centres (dataset poses), where every
# floor point is seen by the images around it; the file's bytes over it.
xs, ys = [], []
for line in open(os.path.join(d, "map", "groundtruth.tum")):
    f = line.split()
    xs.append(float(f[1])); ys.append(float(f[2]))
area = (max(xs) - min(xs)) * (max(ys) - min(ys))
for kind in ("images", "landmarks"):
    r = json.load(open(os.path.join(d, kind + ".json")))
    size = os.path.getsize(os.path.join(d, kind + ".fmap"))
    log = open(os.path.join(d, kind + ".log")).read()
    m = re.search(r"(\d+) landmarks in", log)
    marks = m.group(1) if m else "-"
    ok = 100.0 * (1.0 - r["failure_rate"])
    print(f"| {name} | {kind} | {len(xs)} | {marks} | {size / 1e6:.2f} | {size / area / 1e6:.2f} "
          f"| {r['median_position_mm']:.4f} | {r['p95_position_mm']:.4f} | {ok:.1f} % "
          f"| {r['success_rate'] * 100:.1f} % | {r['graph_to_pose']['median_ms']:.3f} |")
PY
}

echo "| floor | map | images | landmarks | file (MB) | MB/m^2 (image centres' box) | median (mm) | p95 (mm) | placed | under 5 mm | graph -> pose median (ms) |"
echo "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"
E=$OUT/epoxy
[ -d "$E/query" ] || "$FLOOR" synth --out "$E" --area "$AREA" --queries "$QUERIES" --seed 3 --quiet
evaluate "$E" "epoxy ${AREA} m, clean"
C=$OUT/concrete
[ -d "$C/query" ] || "$FLOOR" synth --out "$C" --area 0.2 --queries "$QUERIES" --seed 5 --texture concrete \
    --capture moderate --floor-change 0.1 --quiet
evaluate "$C" "concrete 0.2 m, moderate capture, 10 % floor change"
echo

# Tracking: a smooth trajectory through the epoxy floor's map, `floor run` with each map.
T=$OUT/trajectory
[ -d "$T/query" ] || "$FLOOR" synth --out "$T" --area 0.3 --queries 600 --query-path trajectory --seed 7 --quiet
[ -f "$T/images.fmap" ] || "$FLOOR" map --dataset "$T/map" --out "$T/images.fmap" --quiet 2>/dev/null
[ -f "$T/landmarks.fmap" ] || "$FLOOR" map --dataset "$T/map" --out "$T/landmarks.fmap" --landmarks-only --quiet 2>/dev/null
for kind in images landmarks; do
    rm -rf "$T/run-$kind"
    "$FLOOR" run --map "$T/$kind.fmap" --dataset "$T/query" --out "$T/run-$kind" 2>"$T/run-$kind.log" >/dev/null
done
python3 - "$T" <<'PY'
import csv, os, statistics, sys
t = sys.argv[1]
truth = {}
for line in open(os.path.join(t, "query", "groundtruth.tum")):
    f = line.split()
    truth[round(float(f[0]), 6)] = (float(f[1]), float(f[2]))
print("| tracking (600 frames, 0.3 m trajectory) | map | tracked | placed | median (mm) | beyond SIFT, median (ms) |")
print("| --- | --- | ---: | ---: | ---: | ---: |")
for kind in ("images", "landmarks"):
    rows = list(csv.DictReader(open(os.path.join(t, f"run-{kind}", "frames.csv"))))
    ok = [r for r in rows if r["status"] == "ok"]
    tracked = sum(r["mode"] == "tracked" for r in rows)
    errs = []
    for r in ok:
        x, y = truth[round(float(r["timestamp"]), 6)]
        errs.append(((float(r["x"]) - x) ** 2 + (float(r["y"]) - y) ** 2) ** 0.5 * 1e3)
    summary = open(os.path.join(t, f"run-{kind}.log")).read().splitlines()[-1]
    beyond = summary.split("beyond SIFT median ")[1].split(" ms")[0]
    print(f"| | {kind} | {tracked} | {len(ok)} / {len(rows)} | {statistics.median(errs):.4f} | {beyond} |")
PY
