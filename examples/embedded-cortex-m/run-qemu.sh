#!/usr/bin/env bash
# Builds the Cortex-M7 firmware, runs it under QEMU's mps2-an500, and compares its fixes with
# the host's fixes for the same frames. Exits non-zero if QEMU fails, times out, or any fix
# differs beyond the tolerances below.
#
#   ./run-qemu.sh                 regenerate data/ on the host (deterministic), build, run, compare
#   ./run-qemu.sh --no-regenerate use data/ as committed
#
# Environment: QEMU_TIMEOUT (seconds, default 1800).
set -euo pipefail
cd "$(dirname "$0")"

# A fix on the Cortex-M7 may differ from the host's only in the last bits of its floats.
POSITION_TOL_M=1e-6   # one micrometre (the fixes are ~1e-6 m from the truth themselves)
YAW_TOL_RAD=1e-5      # ten microradians
TARGET=thumbv7em-none-eabihf
ELF=${CARGO_TARGET_DIR:-target}/$TARGET/release/floor-embedded-cortex-m
OUT=${CARGO_TARGET_DIR:-target}/qemu-output.txt

command -v qemu-system-arm >/dev/null || {
    echo "qemu-system-arm missing (Debian: apt-get install -y qemu-system-arm)" >&2
    exit 2
}

if [[ "${1:-}" != "--no-regenerate" ]]; then
    echo "== host: data files and host fixes"
    cargo run --release -q -p floor-embedded-host -- data
    if git rev-parse --git-dir >/dev/null 2>&1 && ! git diff --quiet -- data; then
        echo "note: data/ as regenerated differs from the committed files (git diff data/)"
    fi
fi

echo "== firmware build ($TARGET)"
cargo build --release -q -p floor-embedded-cortex-m --target "$TARGET"
llvm-size -A "$ELF" 2>/dev/null | grep -E '^\.(vector_table|text|rodata|data|bss) ' || size -A "$ELF"

echo "== qemu-system-arm -machine mps2-an500 -cpu cortex-m7 (timeout ${QEMU_TIMEOUT:-1800} s)"
status=0
timeout "${QEMU_TIMEOUT:-1800}" qemu-system-arm -machine mps2-an500 -cpu cortex-m7 \
    -semihosting-config enable=on,target=native -nographic -icount shift=0 \
    -kernel "$ELF" >"$OUT" 2>&1 || status=$?
cat "$OUT"
if [[ $status -ne 0 ]]; then
    echo "FAIL: qemu exited with status $status (124 = timeout)" >&2
    exit 1
fi

echo "== compare with data/host-fixes.txt (position $POSITION_TOL_M m, yaw $YAW_TOL_RAD rad)"
awk -v ptol="$POSITION_TOL_M" -v ytol="$YAW_TOL_RAD" '
    function field(line, key,    n, parts, i, kv) {
        n = split(line, parts, " ")
        for (i = 1; i <= n; i++) {
            split(parts[i], kv, "=")
            if (kv[1] == key) return kv[2]
        }
        return ""
    }
    function abs(v) { return v < 0 ? -v : v }
    FNR == NR { if ($1 == "fix") host[$2] = $0; next }
    $1 == "fix" { target[$2] = $0 }
    $1 == "calibration" { cal = field($0, "ticks") / field($0, "insns") }
    $1 == "cost" { cost[$2] = field($0, "ticks") }
    END {
        bad = 0; n = 0
        for (i = 0; i in host; i++) {
            n++
            h = host[i]; t = target[i]
            if (t == "") { print "frame " i ": no fix from the firmware"; bad++; continue }
            split(h, hp, " "); split(t, tp, " ")
            if (hp[3] != tp[3]) { print "frame " i ": status " tp[3] ", host " hp[3]; bad++; continue }
            if (hp[3] != "ok") continue
            dx = abs(field(t, "x") - field(h, "x")); dy = abs(field(t, "y") - field(h, "y"))
            dyaw = abs(field(t, "yaw") - field(h, "yaw"))
            same = field(t, "inliers") == field(h, "inliers") && field(t, "used") == field(h, "used")
            ok = dx <= ptol && dy <= ptol && dyaw <= ytol && same
            printf "frame %s: dx=%.3g m dy=%.3g m dyaw=%.3g rad inliers %s/%s %s", i, dx, dy, dyaw,
                field(t, "inliers"), field(h, "inliers"), ok ? "ok" : "MISMATCH"
            if (cal > 0 && cost[i] != "") printf "  instructions=%.0f", cost[i] / cal
            printf "\n"
            if (!ok) bad++
        }
        if (n == 0) { print "no host fixes"; exit 1 }
        print n - bad " passed, " bad " failed"
        exit bad > 0
    }' data/host-fixes.txt "$OUT"
