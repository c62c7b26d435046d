#!/usr/bin/env bash
# Tracking on a trajectory, with kidnaps: `floor run` (tracking with guided matching, the
# default) against tracking with exhaustive matching (`--guide-mm 0`) and `floor run
# --no-tracking` on the same frames, and the wrong fixes accepted.
#
#   FLOOR=target/release/floor bash scripts/tracking.sh [OUT] [SEGMENTS] [FRAMES_PER_SEGMENT]
#
# Renders a smooth trajectory query set at the paper's 808x608 (fast SIFT maps), then plays a
# sequence of SEGMENTS runs of FRAMES_PER_SEGMENT consecutive frames, each starting at a random
# place of the trajectory (a kidnap between segments: the pose jumps, the clock does not),
# through `floor run --images` at 60 Hz. A fix is wrong when it is more than 1 mm from the
# truth. Figures are printed as a Markdown table.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-/tmp/floor-tracking}
SEGMENTS=${2:-20}
PER=${3:-500}
FLOOR=${FLOOR:-target/release/floor}
[ -x "$FLOOR" ] || cargo build --release -p floor-cli
mkdir -p "$OUT"
if [ ! -f "$OUT/m.fmap" ]; then
    "$FLOOR" synth --out "$OUT/set" --area 0.3 --queries 1000 --query-path trajectory --seed 7
    "$FLOOR" map --dataset "$OUT/set/map" --out "$OUT/m.fmap" --fast --quiet
fi
python3 - "$OUT" "$SEGMENTS" "$PER" <<'PY'
import os, random, sys
out, segments, per = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
q = os.path.join(out, "set", "query")
rows = [l.split(",") for l in open(os.path.join(q, "images.csv")).read().splitlines()[1:]]
truth = {}
for l in open(os.path.join(q, "groundtruth.tum")):
    f = l.split()
    truth[round(float(f[0]), 6)] = f[1:]
seq = os.path.join(out, "kidnapped")
os.makedirs(seq, exist_ok=True)
for f in os.listdir(seq):
    os.remove(os.path.join(seq, f))
rng = random.Random(1)
n = 0
starts = []
with open(os.path.join(out, "kidnapped-truth.tum"), "w") as t:
    for s in range(segments):
        starts.append(n)
        start = rng.randrange(0, len(rows) - per) if len(rows) > per else 0
        for i in range(start, start + min(per, len(rows))):
            ts, image = float(rows[i][0]), rows[i][1]
            os.symlink(os.path.abspath(os.path.join(q, image)), os.path.join(seq, f"{n:06d}.png"))
            t.write(f"{n / 60.0} " + " ".join(truth[round(ts, 6)]) + "\n")
            n += 1
with open(os.path.join(out, "kidnaps.txt"), "w") as k:
    k.write(" ".join(map(str, starts[1:])) + "\n")
print(f"{n} frames in {segments} segments ({segments - 1} kidnaps)", file=sys.stderr)
PY
for mode in tracking tracking-exhaustive no-tracking; do
    case $mode in
        tracking) flag= ;;
        tracking-exhaustive) flag="--guide-mm 0" ;;
        no-tracking) flag=--no-tracking ;;
    esac
    # shellcheck disable=SC2086
    "$FLOOR" run --map "$OUT/m.fmap" --images "$OUT/kidnapped" --rate 60 \
        --camera "$OUT/set/query/dataset.toml" --fast $flag --out "$OUT/run-$mode" 2> "$OUT/run-$mode.log"
    tail -n 1 "$OUT/run-$mode.log"
done
python3 - "$OUT" "$SEGMENTS" <<'PY'
import csv, math, os, statistics, sys
out, segments = sys.argv[1], int(sys.argv[2])
truth = [l.split() for l in open(os.path.join(out, "kidnapped-truth.tum"))]
def q(n, p):
    v = sorted(n)
    return v[min(len(v) - 1, max(0, math.ceil(p * len(v)) - 1))] if v else float("nan")
kidnaps = [int(i) for i in open(os.path.join(out, "kidnaps.txt")).read().split()]
print("| run | frames | placed | tracked | relocalized | global | lost | wrong (> 1 mm) | median error mm | kidnaps placed in their own frame | image -> pose median ms (tracked frames) | p99 ms | beyond SIFT median ms (all frames) |")
print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
for mode in ("tracking", "tracking-exhaustive", "no-tracking"):
    summary = open(os.path.join(out, f"run-{mode}.log")).read().splitlines()[-1]
    beyond = summary.split("beyond SIFT median ")[1].split(" ms")[0]
    rows = list(csv.DictReader(open(os.path.join(out, f"run-{mode}", "frames.csv"), newline="")))
    modes = {m: sum(r["mode"] == m for r in rows) for m in ("tracked", "relocalized", "global", "lost")}
    errs, wrong, lat, lat_t = [], 0, [], []
    for r, t in zip(rows, truth):
        lat.append(float(r["latency_ms"]))
        if r["mode"] == "tracked":
            lat_t.append(float(r["latency_ms"]))
        if r["status"] != "ok":
            continue
        e = math.hypot(float(r["x"]) - float(t[1]), float(r["y"]) - float(t[2])) * 1e3
        errs.append(e)
        wrong += e > 1.0
    ok = sum(r["status"] == "ok" for r in rows)
    def placed(i):
        r, t = rows[i], truth[i]
        return r["status"] == "ok" and math.hypot(float(r["x"]) - float(t[1]), float(r["y"]) - float(t[2])) * 1e3 <= 1.0
    caught = sum(placed(i) for i in kidnaps)
    sel = lat_t if lat_t else lat
    print(f"| {mode} | {len(rows)} | {ok} | {modes['tracked']} | {modes['relocalized']} | {modes['global']} | {modes['lost']} | {wrong} | {statistics.median(errs):.4f} | {caught} of {len(kidnaps)} | {statistics.median(sel):.3f} | {q(sel, 0.99):.3f} | {beyond} |")
PY
