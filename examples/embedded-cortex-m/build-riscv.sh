#!/usr/bin/env bash
# Builds the firmware's inference path for riscv32imac-unknown-none-elf and checks that the
# ELF really holds it: symbols of every crate on the path, and a text size that only the whole
# path explains (a build whose localizer was optimised away has a few KiB of text).
set -euo pipefail
cd "$(dirname "$0")"
TARGET=riscv32imac-unknown-none-elf
ELF=${CARGO_TARGET_DIR:-target}/$TARGET/release/floor-embedded-riscv
MIN_TEXT=65536

cargo build --release -q -p floor-embedded-riscv --target "$TARGET"
llvm-size -A "$ELF" 2>/dev/null | grep -E '^\.(text|rodata|data|bss) ' || size -A "$ELF"
text=$( (llvm-size -A "$ELF" 2>/dev/null || size -A "$ELF") | awk '$1 == ".text" { print $2 }')
symbols=$( (llvm-nm -C "$ELF" 2>/dev/null || nm -C "$ELF") | grep -oE ' floor_[a-z]+::' | sort -u | tr -d ' :' | tr '\n' ' ')
echo "crates with code in the ELF: $symbols"
fail=0
for crate in floor_graph floor_gcn floor_db floor_pose floor_localize; do
    [[ " $symbols " == *" $crate "* ]] || { echo "FAIL: no code of $crate linked" >&2; fail=1; }
done
if (( text < MIN_TEXT )); then
    echo "FAIL: .text is $text bytes, below $MIN_TEXT: the inference path was optimised away" >&2
    fail=1
fi
(( fail == 0 )) && echo "ok: $TARGET build links the whole inference path (.text $text bytes)"
exit $fail
