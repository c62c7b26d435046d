#!/usr/bin/env bash
# Kill tests: `floor map`, `floor synth`, `floor import` and `floor locate` killed with SIGINT or SIGKILL at a
# random moment, RUNS times each; after every kill the output must be absent (only when there
# was none before), the earlier good output byte for byte, or the complete new output byte
# for byte: never a damaged or mixed one. After SIGINT no hidden temporary may be left; after
# SIGKILL (which cannot be caught) leftover temporaries are counted, then deleted.
#
#   FLOOR=target/release/floor bash scripts/kill-tests.sh [OUT] [RUNS] [COMMANDS]
#
# OUT (default /tmp/floor-kill) holds the inputs and the runs; RUNS defaults to 50; COMMANDS
# to "map synth import locate". Odd runs start with an earlier output in place, even runs without.
# The kill moment is uniform in [0, 1.2 x the command's uninterrupted time], so some runs
# finish before the signal. Not part of CI: it is a long campaign.
#
# Adding a command (e.g. `floor locate`, whose estimate.tum and frames.csv must be both old
# or both new): write `prepare_NAME` (make its inputs and set OLD_ARGS, NEW_ARGS and OUTPUT,
# the file or folder it writes) and add NAME to COMMANDS; the campaign does the rest.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-/tmp/floor-kill}
RUNS=${2:-50}
COMMANDS=${3:-"map synth import locate"}
FLOOR=${FLOOR:-target/release/floor}
[ -x "$FLOOR" ] || cargo build --release -p floor-cli
FLOOR=$(realpath "$FLOOR")
mkdir -p "$OUT"
OUT=$(realpath "$OUT")

# The identity of an output: a hash over every (non-hidden) file's path and sha256, or
# "absent" (also a folder without files: `synth` makes the --out folder before its sets).
digest() {
    local p=$1
    if [ -f "$p" ]; then
        sha256sum <"$p" | cut -d' ' -f1
    elif [ -d "$p" ] && [ -n "$(find "$p" -type f ! -path '*/.*' -print -quit)" ]; then
        (cd "$p" && find . -type f ! -path '*/.*' -print0 | sort -z | xargs -0 -r sha256sum) |
            sha256sum | cut -d' ' -f1
    else
        echo absent
    fi
}

# Hidden entries (temporaries) anywhere under a folder.
hidden() { find "$1" -mindepth 1 -name '.*' | sort; }

# Two small synthetic sets (old and new, other seeds), shared by the commands.
prepare_sets() {
    [ -f "$OUT/sets/old/map/dataset.toml" ] && [ -f "$OUT/sets/new/map/dataset.toml" ] && return
    rm -rf "$OUT/sets"
    "$FLOOR" synth --out "$OUT/sets/old" --half --area 0.1 --queries 10 --seed 1 --quiet >/dev/null
    "$FLOOR" synth --out "$OUT/sets/new" --half --area 0.12 --queries 10 --seed 2 --quiet >/dev/null
}

prepare_synth() {
    OLD_ARGS=(synth --half --area 0.1 --queries 20 --seed 1 --quiet --out "$WORK/site")
    NEW_ARGS=(synth --half --area 0.12 --queries 30 --seed 2 --quiet --out "$WORK/site")
    OUTPUT=$WORK/site
}

prepare_map() {
    prepare_sets
    OLD_ARGS=(map --dataset "$OUT/sets/old/map" --quiet --out "$WORK/floor.fmap")
    NEW_ARGS=(map --dataset "$OUT/sets/new/map" --quiet --out "$WORK/floor.fmap")
    OUTPUT=$WORK/floor.fmap
}

# A Micro-GPS database.txt over a set's images: translations from the truth (mm / 0.05),
# rotation from the yaw, as the importer reads them.
microgps_db() {
    python3 - "$1" "$2" <<'PY'
import math, os, sys
src, db = sys.argv[1], sys.argv[2]
poses = {}
for l in open(os.path.join(src, "groundtruth.tum")):
    f = l.split()
    x, y, qz, qw = float(f[1]), float(f[2]), float(f[6]), float(f[7])
    poses[round(float(f[0]), 6)] = (x, y, 2 * math.atan2(qz, qw))
lines = []
for row in open(os.path.join(src, "images.csv")).read().splitlines()[1:]:
    t, image = row.split(",")
    x, y, yaw = poses[round(float(t), 6)]
    c, s = math.cos(yaw), math.sin(yaw)
    px, py = x * 1e3 / 0.05, -y * 1e3 / 0.05
    lines += [os.path.join(src, image), f"{c} {s} {px} {-s} {c} {py} 0 0 1"]
open(db, "w").write("\n".join(lines) + "\n")
PY
}

prepare_import() {
    prepare_sets
    microgps_db "$OUT/sets/old/query" "$WORK/old.txt"
    microgps_db "$OUT/sets/new/map" "$WORK/new.txt"
    OLD_ARGS=(import --microgps "$WORK/old.txt" --mm-per-px 0.05 --out "$WORK/imported")
    NEW_ARGS=(import --microgps "$WORK/new.txt" --mm-per-px 0.05 --out "$WORK/imported")
    OUTPUT=$WORK/imported
}

total_bad=0
report=()
# `floor locate`: the run folder (frames.csv and estimate.tum) must be both old or both new.
# Its identity leaves out frames.csv's latency_ms column, the one field that differs between
# two complete runs.
prepare_locate() {
    prepare_sets
    [ -f "$OUT/sets/old-fast.fmap" ] ||
        "$FLOOR" map --dataset "$OUT/sets/old/map" --fast --quiet --out "$OUT/sets/old-fast.fmap" >/dev/null 2>&1
    OLD_ARGS=(locate --map "$OUT/sets/old-fast.fmap" --dataset "$OUT/sets/old/query" --fast --k 2 --quiet --out "$WORK/run")
    NEW_ARGS=(locate --map "$OUT/sets/old-fast.fmap" --dataset "$OUT/sets/old/query" --fast --k 3 --quiet --out "$WORK/run")
    OUTPUT=$WORK/run
}

digest_locate() {
    local p=$1
    if [ -f "$p/frames.csv" ] && [ -f "$p/estimate.tum" ]; then
        { python3 -c 'import csv, sys
for row in csv.reader(open(sys.argv[1], newline="")):
    del row[8]
    print(row)' "$p/frames.csv"; cat "$p/estimate.tum"; } | sha256sum | cut -d' ' -f1
    else
        digest "$p"
    fi
}

# The identity of the output of the command being tested.
out_digest() {
    if declare -F "digest_$cmd" >/dev/null; then "digest_$cmd" "$1"; else digest "$1"; fi
}

for cmd in $COMMANDS; do
    WORK=$OUT/$cmd
    rm -rf "$WORK" "$OUT/pristine-$cmd"
    mkdir -p "$WORK"
    "prepare_$cmd"
    # The earlier good output, kept aside, and the complete new output's identity and time.
    "$FLOOR" "${OLD_ARGS[@]}" >/dev/null 2>&1
    cp -a "$OUTPUT" "$OUT/pristine-$cmd"
    old=$(out_digest "$OUTPUT")
    rm -rf "$OUTPUT"
    t0=$(date +%s.%N)
    "$FLOOR" "${NEW_ARGS[@]}" >/dev/null 2>&1
    t1=$(date +%s.%N)
    new=$(out_digest "$OUTPUT")
    [ "$old" != "$new" ] || { echo "$cmd: old and new outputs are identical" >&2; exit 1; }
    # Run again: the complete output must be the same bytes each time.
    rm -rf "$OUTPUT"
    "$FLOOR" "${NEW_ARGS[@]}" >/dev/null 2>&1
    [ "$(out_digest "$OUTPUT")" = "$new" ] || { echo "$cmd: output not reproducible" >&2; exit 1; }
    secs=$(python3 -c "print($t1 - $t0)")
    declare -A seen=([old]=0 [new]=0 [absent]=0 [bad]=0)
    int_runs=0 kill_runs=0 int_left=0 kill_left=0
    for i in $(seq 1 "$RUNS"); do
        rm -rf "$OUTPUT"
        had_old=$((i % 2))
        [ "$had_old" = 1 ] && cp -a "$OUT/pristine-$cmd" "$OUTPUT"
        if [ $((RANDOM % 2)) = 0 ]; then sig=INT; else sig=KILL; fi
        delay=$(python3 -c "import random; print(f'{random.uniform(0, 1.2 * $secs):.3f}')")
        "$FLOOR" "${NEW_ARGS[@]}" >/dev/null 2>&1 &
        pid=$!
        sleep "$delay"
        kill -s "$sig" "$pid" 2>/dev/null || true
        wait "$pid" 2>/dev/null || true
        got=$(out_digest "$OUTPUT")
        if [ "$got" = "$new" ]; then
            outcome=new
        elif [ "$got" = "$old" ] && [ "$had_old" = 1 ]; then
            outcome=old
        elif [ "$got" = absent ] && [ "$had_old" = 0 ]; then
            outcome=absent
        else
            outcome=bad
            echo "$cmd run $i: SIG$sig after ${delay}s left a damaged or mixed output" >&2
        fi
        seen[$outcome]=$((seen[$outcome] + 1))
        left=$(hidden "$WORK" | wc -l)
        if [ "$sig" = INT ]; then
            int_runs=$((int_runs + 1))
            int_left=$((int_left + left))
            if [ "$left" != 0 ]; then
                total_bad=$((total_bad + 1))
                echo "$cmd run $i: SIGINT after ${delay}s left temporaries:" >&2
                hidden "$WORK" >&2
            fi
        else
            kill_runs=$((kill_runs + 1))
            kill_left=$((kill_left + left))
        fi
        hidden "$WORK" | xargs -r rm -rf
    done
    total_bad=$((total_bad + seen[bad]))
    report+=("| \`floor $cmd\` | $RUNS | $int_runs / $kill_runs | ${seen[old]} | ${seen[new]} | ${seen[absent]} | ${seen[bad]} | $int_left | $kill_left | $(printf %.1f "$secs") s |")
    unset seen
done

echo "| command | runs | SIGINT / SIGKILL | earlier output intact | complete new output | absent (none before) | damaged or mixed | temporaries left after SIGINT | temporaries left after SIGKILL | uninterrupted run |"
echo "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"
printf '%s\n' "${report[@]}"
[ "$total_bad" = 0 ]
