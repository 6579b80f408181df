#!/usr/bin/env bash
# Flight-CPU instruction counts: executed guest instructions per 256x256 frame for the
# geometry path, two int8 networks and the whole hybrid frame, counted by a QEMU TCG plugin
# (bench/qemu_insn/insn_count.c) under qemu-user, on PowerPC 750, RISC-V 64 with and
# without vectors, AArch64 and x86_64; then estimated seconds per frame on a 200 MHz RAD750
# and a 1 GHz SiFive X280 (instructions x CPI / clock, CPI ranges below). Estimates, not
# measurements on those CPUs.
#
#   bash bench/flight_cpu.sh [OUT_DIR]
#
# OUT_DIR (default: a new /tmp/flight_cpu.XXXXXX) gets the plugin, counts/ (one file per
# run), logs/, counts.tsv (per-frame figures) and table.md (the README's table). Every run
# builds the plugin and the workload (tests/examples/flight_workload.rs) from source, in
# release, one target dir per variant under ${CARGO_TARGET_DIR:-target}/flight-cpu/ (the
# RUSTFLAGS differ). A workload is run with N = 0 and N = 1 frames and the counts
# subtracted, so start-up, frame synthesis and model checks cancel.
#
# Environment: FLIGHT_VARIANTS (default: all, see VARIANTS below), FLIGHT_WORKLOADS
# (default "geometry unet8 shipped frame"), FLIGHT_BLOB (a multitask .rgm: `shipped` and
# `frame` run it instead of the shipped model, and `geometry` and `frame` run the golden
# scene scaled to its input size; e.g. the shipped model quantized for 128x128).
# Needs: cc, qemu-user (7.2 tested; -plugin support), the cross linkers of
# .cargo/config.toml (gcc-powerpc-linux-gnu, gcc-aarch64-linux-gnu, gcc-riscv64-linux-gnu
# and their libc6-dev-*-cross) and the rustup targets powerpc-unknown-linux-gnu,
# aarch64-unknown-linux-gnu, riscv64gc-unknown-linux-gnu.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-$(mktemp -d /tmp/flight_cpu.XXXXXX)}
mkdir -p "$out/counts" "$out/logs"
out=$(cd "$out" && pwd)
base=${CARGO_TARGET_DIR:-target}/flight-cpu
workloads=${FLIGHT_WORKLOADS:-geometry unet8 shipped frame}

# name -> target triple | RUSTFLAGS | qemu command | plugin options | description
declare -A VARIANT=(
    [x86_64]="x86_64-unknown-linux-gnu||qemu-x86_64 -cpu max||x86_64, default build (SSE2)"
    [x86_64-v3]="x86_64-unknown-linux-gnu|-C target-cpu=x86-64-v3|qemu-x86_64 -cpu max||x86_64, x86-64-v3 build (AVX2)"
    [aarch64]="aarch64-unknown-linux-gnu||qemu-aarch64 -cpu max -L /usr/aarch64-linux-gnu||AArch64, default build (NEON)"
    [aarch64-dotprod]="aarch64-unknown-linux-gnu|-C target-feature=+dotprod|qemu-aarch64 -cpu max -L /usr/aarch64-linux-gnu||AArch64, +dotprod build (sdot)"
    [ppc]="powerpc-unknown-linux-gnu||qemu-ppc -cpu 750 -L /usr/powerpc-linux-gnu||PowerPC 32 BE, default build, qemu -cpu 750"
    [ppc750]="powerpc-unknown-linux-gnu|-C target-cpu=750|qemu-ppc -cpu 750 -L /usr/powerpc-linux-gnu||PowerPC 750 build (-C target-cpu=750), qemu -cpu 750"
    [rv64gc]="riscv64gc-unknown-linux-gnu||qemu-riscv64 -cpu rv64 -L /usr/riscv64-linux-gnu|,rvv=on|RV64GC, no vectors, qemu -cpu rv64"
    [rv64gcv]="riscv64gc-unknown-linux-gnu|-C target-feature=+v|qemu-riscv64 -cpu rv64,v=true,vlen=512,vext_spec=v1.0 -L /usr/riscv64-linux-gnu|,rvv=on|RV64GCV (+v: RVV assembly convolution), qemu vlen=512"
)
VARIANTS=(x86_64 x86_64-v3 aarch64 aarch64-dotprod ppc ppc750 rv64gc rv64gcv)
if [ -n "${FLIGHT_VARIANTS:-}" ]; then read -r -a VARIANTS <<<"$FLIGHT_VARIANTS"; fi

qemu-ppc --version | head -n1 | tee "$out/qemu_version.txt"
plugin=$out/libinsn_count.so
cc -shared -fPIC -O2 -Wall -Wextra -fvisibility=hidden -o "$plugin" bench/qemu_insn/insn_count.c

: >"$out/runs.tsv"
failed=()
for v in "${VARIANTS[@]}"; do
    [ -n "${VARIANT[$v]:-}" ] || { echo "unknown variant $v (known: ${!VARIANT[*]})" >&2; exit 2; }
    IFS='|' read -r triple flags qemu popts desc <<<"${VARIANT[$v]}"
    echo "=== $v: $desc"
    command -v "${qemu%% *}" >/dev/null || { echo "${qemu%% *} not found (Debian: qemu-user)" >&2; exit 1; }
    CARGO_TARGET_DIR=$base/$v RUSTFLAGS=$flags cargo build -q --release -p regolith-tests \
        --example flight_workload --target "$triple"
    bin=$base/$v/$triple/release/examples/flight_workload
    for w in $workloads; do
        for n in 0 1; do
            c=$out/counts/$v.$w.$n.txt
            # A failing run is reported and left out of the table ("-"); the others go on.
            # shellcheck disable=SC2086 # $qemu is a command line
            if ! $qemu -plugin "$plugin,out=$c$popts" "$bin" "$w" "$n" ${FLIGHT_BLOB:+"$FLIGHT_BLOB"} \
                >"$out/logs/$v.$w.$n.log" \
                2>"$out/logs/$v.$w.$n.err"; then
                echo "!!! $v $w N=$n failed: $(tail -n 3 "$out/logs/$v.$w.$n.err")" >&2
                failed+=("$v/$w")
                continue 2
            fi
            printf '%s\t%s\t%s\t%s\t%s\t%s\t%s\n' "$v" "$w" "$n" \
                "$(sed -n 's/^insns //p' "$c")" "$(sed -n 's/^vector_insns //p' "$c")" \
                "$(sed -n 's/.* macs=\([0-9]*\).*/\1/p' "$out/logs/$v.$w.$n.log")" \
                "$desc" >>"$out/runs.tsv"
        done
        echo "  $w: $(cat "$out/logs/$v.$w.1.log")"
    done
done

python3 - "$out" <<'PY'
import collections, math, os, sys

out = sys.argv[1]
# The estimate: seconds = instructions x CPI / clock, as a range over the CPIs below (the
# reasons are in bench/README.md, "Flight CPUs").
RAD750_HZ = 200e6
RAD750_CPI = (1.0, 1.5)  # PowerPC 750 on integer code with cache misses
X280_HZ = 1e9
X280_CPI = (0.8, 1.2)  # scalar instructions, in-order dual-issue
X280_VEC_CYCLES = (1.0, 8.0)  # per vector instruction: VL x SEW / datapath width
MAC_TARGET_PPC = 3  # issue 12: at most 3 instructions per MAC on PowerPC 750
FRAME_BUDGET_S = 5  # issue 12: the whole hybrid frame on a RAD750 in 5 s or less

runs = collections.defaultdict(dict)
desc, order = {}, []
for line in open(f"{out}/runs.tsv"):
    v, w, n, ins, vec, macs, d = line.rstrip("\n").split("\t")
    if not ins:  # the plugin wrote no count
        continue
    runs[(v, w)][int(n)] = (int(ins), int(vec or 0), int(macs or 0))
    desc[v] = d
    if v not in order:
        order.append(v)

def per_frame(v, w):
    """(instructions, vector instructions, MACs) of one frame, or None."""
    r = runs.get((v, w))
    if not r or 0 not in r or 1 not in r:
        return None
    (i0, v0, _), (i1, v1, macs) = r[0], r[1]
    return i1 - i0, v1 - v0, macs

def seconds(v, ins, vec):
    """(low, high, flight CPU) for the CPU the variant stands for, or None."""
    if v.startswith("ppc"):
        return ins * RAD750_CPI[0] / RAD750_HZ, ins * RAD750_CPI[1] / RAD750_HZ, "RAD750 200 MHz"
    if v.startswith("rv64"):
        s = ins - vec
        lo = (s * X280_CPI[0] + vec * X280_VEC_CYCLES[0]) / X280_HZ
        hi = (s * X280_CPI[1] + vec * X280_VEC_CYCLES[1]) / X280_HZ
        return lo, hi, "X280 1 GHz"
    return None

workloads = ("geometry", "unet8", "shipped", "frame")
with open(f"{out}/counts.tsv", "w") as f:
    f.write("variant\tworkload\tinsns_per_frame\tvector_insns_per_frame\tmacs\tinsns_per_mac"
            "\test_s_low\test_s_high\tflight_cpu\n")
    for v in order:
        for w in workloads:
            p = per_frame(v, w)
            if p is None:
                continue
            ins, vec, macs = p
            ipm = f"{ins / macs:.3f}" if macs else ""
            s = seconds(v, ins, vec)
            lo, hi, cpu = (f"{s[0]:.3f}", f"{s[1]:.3f}", s[2]) if s else ("", "", "")
            f.write(f"{v}\t{w}\t{ins}\t{vec}\t{macs}\t{ipm}\t{lo}\t{hi}\t{cpu}\n")

def m(x):
    return f"{x / 1e6:,.1f} M"

def cell(v, w, per_mac):
    p = per_frame(v, w)
    if p is None:
        return "-"
    ins, _, macs = p
    return f"{m(ins)} ({ins / macs:.2f})" if per_mac and macs else m(ins)

def cell_s(v, w):
    p = per_frame(v, w)
    s = p and seconds(v, p[0], p[1])
    return f"{s[0]:.2f}-{s[1]:.2f} s" if s else "-"

rows = [
    "| Target (build; emulated CPU) | Geometry | UNet-8 (insns/MAC) | Shipped multitask UNet-8 (insns/MAC) "
    "| Whole hybrid frame | Flight CPU | Est. geometry | Est. shipped network | Est. whole frame |",
    "|---|---:|---:|---:|---:|---|---:|---:|---:|",
]
for v in order:
    g = per_frame(v, "geometry")
    s = g and seconds(v, g[0], g[1])
    rows.append(f"| {desc[v]} | {cell(v, 'geometry', False)} | {cell(v, 'unet8', True)} "
                f"| {cell(v, 'shipped', True)} | {cell(v, 'frame', False)} | {s[2] if s else '-'} "
                f"| {cell_s(v, 'geometry')} | {cell_s(v, 'shipped')} | {cell_s(v, 'frame')} |")
notes = []
for w, name in (("unet8", "UNet-8 (tests/golden/unet8_semantic.rgm)"),
                ("shipped", f"FLIGHT_BLOB {os.environ['FLIGHT_BLOB']} (its own input size)"
                 if os.environ.get("FLIGHT_BLOB") else
                 "shipped multitask UNet-8 (regolith_models::DEFAULT)")):
    macs = next((p[2] for p in (per_frame(v, w) for v in order) if p), None)
    if macs:
        notes.append(f"- MACs per frame, {name}: {macs:,}")
for v in order:
    p = per_frame(v, "frame")
    if v.startswith("rv64") and p and p[0]:
        notes.append(f"- {v}: {p[1]:,} of the whole frame's instructions ({p[1] / p[0] * 100:.1f} %) "
                     "are vector instructions (counted as one each)")
notes.append(f"- Estimates: instructions x CPI / clock. RAD750: CPI {RAD750_CPI[0]}-{RAD750_CPI[1]} at "
             f"{RAD750_HZ / 1e6:.0f} MHz. X280: scalar CPI {X280_CPI[0]}-{X280_CPI[1]}, "
             f"{X280_VEC_CYCLES[0]:.0f}-{X280_VEC_CYCLES[1]:.0f} cycles per vector instruction, "
             f"{X280_HZ / 1e9:.0f} GHz. Not measured on those CPUs.")
# What a 5 s hybrid frame on the RAD750 leaves for the network at 3 insns/MAC.
g = per_frame("ppc750", "geometry") or per_frame("ppc", "geometry")
shipped = next((p[2] for p in (per_frame(v, "shipped") for v in order) if p), None)
if g:
    for cpi in RAD750_CPI:
        total = FRAME_BUDGET_S * RAD750_HZ / cpi
        left = total - g[0]
        budget_macs = left / MAC_TARGET_PPC
        # (The input size that fits, from the shipped model's 256x256 MACs; not with FLIGHT_BLOB.)
        side = f"; the shipped topology at a {256 * math.sqrt(budget_macs / shipped):.0f}x" \
               f"{256 * math.sqrt(budget_macs / shipped):.0f} input (MACs scale with pixels)" \
            if shipped and not os.environ.get("FLIGHT_BLOB") else ""
        notes.append(f"- RAD750, {FRAME_BUDGET_S} s per frame at CPI {cpi}: {m(total)} instructions; after "
                     f"today's geometry ({m(g[0])}) {m(left)} for the network, "
                     f"{budget_macs / 1e6:,.0f} M MACs at {MAC_TARGET_PPC} insns/MAC{side}")
text = "\n".join(rows) + "\n\n" + "\n".join(notes) + "\n"
open(f"{out}/table.md", "w").write(text)
print(text)
PY
echo "counts: $out/counts.tsv, table: $out/table.md"
if ((${#failed[@]})); then
    echo "!!! failed runs (shown as - in the table): ${failed[*]}" >&2
    exit 1
fi
