#!/usr/bin/env bash
# C interface check (regolith-ffi): the C test program core/ffi/tests/c/pipeline_test.c,
# compiled against the committed header core/ffi/include/regolith.h and the static library,
# run on
#   - x86_64 (host gcc), and
#   - 32-bit big-endian PowerPC (powerpc-linux-gnu-gcc, static link, qemu-ppc);
# each run must print the Rust golden lines of tests/src/pipeline.rs (EXPECTED: the 32x32
# case; EXPECTED_FULL: 256x256 with the shipped model) and pass the program's error-path
# checks. Also checks the header compiles as C++ (F Prime is C++) and
# that the bare-metal (no std) static library builds for Cortex-M7.
#
# Usage: scripts/ffi_check.sh        (after scripts/cross_check.sh has installed the
#                                     PowerPC target, cross gcc and qemu-user)
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

T0=$(date +%s)
section() { echo; echo "=== [ffi_check +$(($(date +%s) - T0))s] $* ==="; }

TARGET_DIR=${CARGO_TARGET_DIR:-target}
OUT="$TARGET_DIR/ffi-check"
mkdir -p "$OUT"
MODEL=tests/golden/unet_tiny_2head.rgm
MODEL_FULL=runner/models/files/appearance_mt8.rgm
expected() { sed -n "s/^pub const $1: &str = \"\(.*\)\";\$/\1/p" tests/src/pipeline.rs; }
EXPECTED=$(expected EXPECTED)
EXPECTED_FULL=$(expected EXPECTED_FULL)
[ -n "$EXPECTED" ] && [ -n "$EXPECTED_FULL" ] || {
    echo "no EXPECTED / EXPECTED_FULL line in tests/src/pipeline.rs" >&2
    exit 1
}
CFLAGS=(-std=c99 -O2 -Wall -Wextra -Wpedantic -Werror -Icore/ffi/include)
# std's objects in the static library need these on glibc (cargo's native-static-libs).
LIBS=(-lpthread -ldl -lm)
PPC=powerpc-unknown-linux-gnu
status=0

# run_case LABEL EXE [RUNNER...]: both golden cases.
run_case() {
    local label=$1 exe=$2 mode model want log rc
    shift 2
    for mode in small full; do
        if [ "$mode" = small ]; then model=$MODEL want=$EXPECTED; else model=$MODEL_FULL want=$EXPECTED_FULL; fi
        log="$OUT/${label%% *}-$mode.log"
        section "run on $label ($mode)"
        set +e
        "$@" "$exe" "$model" "$want" "$mode" >"$log" 2>&1
        rc=$?
        set -e
        cat "$log"
        if ((rc != 0)); then
            echo "!!! C test program FAILED on $label, $mode case (exit $rc)"
            status=1
        elif ! grep -qxF "$want" "$log"; then
            echo "!!! $label did not print the $mode golden line"
            status=1
        fi
    done
}

section "header compiles as C++"
printf '#include "regolith.h"\nint main() { RegolithPipeline p; (void)p; return 0; }\n' |
    g++ -x c++ -std=c++11 -Wall -Wextra -Werror -Icore/ffi/include -fsyntax-only -

section "x86_64: cargo build --release -p regolith-ffi; gcc"
cargo build --release -p regolith-ffi --quiet
gcc "${CFLAGS[@]}" core/ffi/tests/c/pipeline_test.c "$TARGET_DIR/release/libregolith_ffi.a" \
    "${LIBS[@]}" -o "$OUT/pipeline_test-x86_64"
run_case x86_64 "$OUT/pipeline_test-x86_64"

section "PowerPC: cargo build --release -p regolith-ffi --target $PPC; powerpc-linux-gnu-gcc -static"
cargo build --release -p regolith-ffi --target "$PPC" --quiet
# The static glibc link warns that std's getaddrinfo/getpwuid_r need the shared glibc at
# run time; the pipeline never calls them.
powerpc-linux-gnu-gcc "${CFLAGS[@]}" -static core/ffi/tests/c/pipeline_test.c \
    "$TARGET_DIR/$PPC/release/libregolith_ffi.a" "${LIBS[@]}" -o "$OUT/pipeline_test-powerpc" \
    2> >(grep -v "statically linked applications requires at runtime\|in function \`std::" >&2)
powerpc-linux-gnu-readelf -h "$OUT/pipeline_test-powerpc" | grep -q "big endian" || {
    echo "!!! the PowerPC program is not big-endian" >&2
    status=1
}
run_case "powerpc (big-endian, qemu-ppc)" "$OUT/pipeline_test-powerpc" qemu-ppc

section "bare metal: cargo build --release -p regolith-ffi --no-default-features --target thumbv7em-none-eabihf"
cargo build --release -p regolith-ffi --no-default-features --target thumbv7em-none-eabihf --quiet

section "done in $(($(date +%s) - T0))s, status $status"
if ((status == 0)); then
    echo "C interface gives the Rust golden digest on x86_64 and PowerPC"
fi
exit "$status"
