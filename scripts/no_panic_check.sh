#!/usr/bin/env bash
# Link-time proof that regolith-core cannot panic (tests/no_panic).
#
# Builds tests/no_panic in release (LTO, panic = "abort") for Cortex-M7
# (thumbv7em-none-eabihf) and 32-bit big-endian PowerPC (powerpc-unknown-linux-gnu, no_std,
# no_main, linked by powerpc-linux-gnu-gcc with -nostartfiles). Its panic handler calls a
# symbol defined nowhere, so each link succeeds only if no panic path survived
# optimisation. On failure the crate is rebuilt with the handler defined (feature
# `report`) and scripts/panic_sites.py lists the functions holding panic calls.
#
# Teeth: the same build with feature `prove_teeth` (one deliberately panicking function)
# must FAIL to link, naming the symbol; otherwise the check proves nothing and fails.
#
# Usage: scripts/no_panic_check.sh [--report]   (--report: also list sites when it passes)
set -euo pipefail

cd "$(dirname "${BASH_SOURCE[0]}")/.."
ROOT=$PWD
CRATE=tests/no_panic
SYMBOL=regolith_core_panic_path_survived
REPORT=0
for arg in "$@"; do
    case "$arg" in
        --report) REPORT=1 ;;
        -h | --help)
            sed -n '2,14p' "$0"
            exit 0
            ;;
        *)
            echo "unknown argument: $arg" >&2
            exit 2
            ;;
    esac
done

TARGETS=(thumbv7em-none-eabihf powerpc-unknown-linux-gnu)
LOG_DIR="$ROOT/target/no-panic"
mkdir -p "$LOG_DIR"

# Final-crate flags only (`cargo rustc`): how each target keeps the exported entry points
# alive without an entry symbol. Cortex-M7 (rust-lld): no section GC at all, the LTO'd
# object holds only what the entry points reach. PowerPC (GNU ld): export them
# (-rdynamic) so section GC keeps them; libc for memcpy/memset.
link_flags() {
    case "$1" in
        thumbv7em-none-eabihf) echo "-C link-dead-code" ;;
        powerpc-unknown-linux-gnu)
            echo "-C linker=powerpc-linux-gnu-gcc -C link-arg=-nostartfiles -C link-arg=-rdynamic -C link-arg=-lc"
            ;;
    esac
}

# build TARGET FEATURES LOG: links the crate; returns cargo's status.
build() {
    local target=$1 features=$2 log=$3 args
    args=(rustc --release --quiet --target "$target")
    [ -n "$features" ] && args+=(--features "$features")
    # shellcheck disable=SC2046
    (cd "$CRATE" && cargo "${args[@]}" -- $(link_flags "$target")) >"$log" 2>&1
}

# Lists the panic call sites of the `report` build for TARGET.
report() {
    local target=$1 bin dis
    local log="$LOG_DIR/report-$target.log"
    if ! command -v llvm-objdump >/dev/null; then
        echo "(llvm-objdump not found, Debian package llvm: cannot list the sites)"
        return
    fi
    # Line tables (no other change to the code) so each site names its source line.
    if ! CARGO_PROFILE_RELEASE_DEBUG=line-tables-only build "$target" report "$log"; then
        echo "!!! the report build failed too (see $log):"
        tail -n 20 "$log"
        return
    fi
    bin="$CRATE/target/$target/release/regolith-no-panic"
    dis="$LOG_DIR/$target.dis"
    llvm-objdump -d -C -l --no-show-raw-insn "$bin" >"$dis"
    python3 scripts/panic_sites.py "$dis"
}

installed=$(rustup target list --installed)
for t in "${TARGETS[@]}"; do
    grep -qx "$t" <<<"$installed" || {
        echo "rustup target $t missing (rustup target add $t)" >&2
        exit 1
    }
done

status=0
for t in "${TARGETS[@]}"; do
    echo "=== no-panic link check: $t"
    log="$LOG_DIR/link-$t.log"
    if build "$t" "" "$log"; then
        echo "ok: no panic path survives in the core's entry points on $t"
        if ((REPORT)); then report "$t"; fi
    else
        status=1
        if grep -q "$SYMBOL" "$log"; then
            echo "!!! $t: a panic path survived: the link left '$SYMBOL' undefined."
            echo "!!! Functions holding panic calls (report build, handler defined):"
            report "$t"
        else
            echo "!!! $t: the build failed for another reason (see $log):"
            tail -n 30 "$log"
            continue # the teeth build would fail the same way
        fi
    fi

    echo "--- teeth: with a deliberately panicking function the link must fail ($t)"
    log="$LOG_DIR/teeth-$t.log"
    if build "$t" prove_teeth "$log"; then
        echo "!!! $t: the prove_teeth build LINKED: the check cannot see panics" >&2
        status=1
    elif grep -q "$SYMBOL" "$log"; then
        echo "ok: prove_teeth fails to link on $t, naming $SYMBOL"
    else
        echo "!!! $t: prove_teeth failed without naming $SYMBOL (see $log):" >&2
        tail -n 30 "$log"
        status=1
    fi
done

if ((status)); then
    echo "no-panic check FAILED"
else
    echo "no-panic check passed on ${TARGETS[*]}"
fi
exit "$status"
