#!/usr/bin/env bash
# Whole hybrid frame: Regolith (core, release, one thread) against the authors' configuration
# (bench/authors_frame.py: two fp32 UNet-64 in onnxruntime, Open3D normals, their Python cost,
# grid and fusion loops, one thread) on the same 256x256 RGB-D frame, in one run; per stage,
# whole frame, ratio, and whether the >= 100x target is met.
#
#   bash bench/hybrid_vs_authors.sh OUT_DIR
#
# 1. Builds `regolith` and the runner example `hybrid_frame` (release).
# 2. The frame: `regolith run --out OUT_DIR/sample` writes the built-in simulated frame as
#    user files (rgb.png, depth.png, camera.json); `hybrid_frame --export-working` writes the
#    working frame the pipeline reads (256x256, downscaled by the core if larger) into
#    OUT_DIR/frame, which both sides then read.
# 3. Regolith: `regolith run` (the hybrid pipeline) on that frame with `--repeat REPEAT`; its
#    summary.json `timings_ms` (total and one key per stage, the fastest of the repeats).
#    Run before and after the authors' side; the faster of the two is compared (the slower
#    one's ratio is printed too). Medians: hybrid_frame --repeat (one Pipeline::process per
#    frame) against the authors' medians.
# 4. Two random-weight UNet-64 ONNX (training/export_random.py, seeds 0 and 1; timing only),
#    cached in MODELS_DIR (default OUT_DIR/models, about 124 MB each).
# 5. bench/authors_frame.py: AUTHORS_RUNS frames after one warm-up (fastest compared, as
#    Regolith's; medians in result.json); start-up separately.
# 6. OUT_DIR/table.md and OUT_DIR/result.json.
#
# Environment: REPEAT (Regolith frames, default 20), AUTHORS_RUNS (default 5), MODELS_DIR;
# NATIVE=1 also times `regolith` built with -C target-cpu=native (in TARGET/native), the
# like-for-like row, since onnxruntime picks AVX2/AVX-512 kernels at run time; the core's
# results are the same bits in every build.
# Needs: cargo; python3 with bench/requirements.txt (torch only for the export); Debian
# libgomp1 and libusb-1.0-0 for Open3D's wheel.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:?usage: bench/hybrid_vs_authors.sh OUT_DIR}
mkdir -p "$out"
out=$(realpath "$out")
repeat=${REPEAT:-20}
authors_runs=${AUTHORS_RUNS:-5}
models=${MODELS_DIR:-$out/models}
log() { echo "== $*" >&2; }
cpu=$(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ *//')
machine="$cpu, $(getconf _NPROCESSORS_ONLN) cores"
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 RAYON_NUM_THREADS=1
log "machine: $machine; load $(cut -d' ' -f1-3 /proc/loadavg)"

cargo build -q --release -p regolith-runner --bin regolith --example hybrid_frame
target=$(cargo metadata --format-version 1 --no-deps | python3 -c 'import json,sys;print(json.load(sys.stdin)["target_directory"])')
bin=$target/release/regolith
driver=$target/release/examples/hybrid_frame
native=${NATIVE:-0}
if [ "$native" = 1 ]; then
    log "building regolith with -C target-cpu=native"
    RUSTFLAGS="-C target-cpu=native" CARGO_TARGET_DIR=$target/native \
        cargo build -q --release -p regolith-runner --bin regolith
fi

# 2. The frame.
"$bin" run --out "$out/sample" --force --repeat 1 >"$out/sample.log" 2>&1
src=$(dirname "$(find "$out/sample" -name camera.json | sort | head -n1)")
for f in rgb.png depth.png camera.json; do
    [ -f "$src/$f" ] || { echo "no $f beside the camera file in $out/sample" >&2; exit 1; }
done
"$driver" --rgb "$src/rgb.png" --depth "$src/depth.png" --camera "$src/camera.json" \
    --export-working "$out/frame" >&2
frame=(--rgb "$out/frame/rgb.png" --depth "$out/frame/depth.png" --camera "$out/frame/camera.json")
log "frame: $src -> $out/frame (256x256 working frame)"

regolith_side() { # $1 = label
    log "Regolith ($1): regolith run --repeat $repeat; load $(cut -d' ' -f1-3 /proc/loadavg)"
    "$bin" run --out "$out/regolith_$1" --force --quiet --repeat "$repeat" "${frame[@]}" \
        >"$out/regolith_$1.log" 2>&1
    "$driver" "${frame[@]}" --repeat "$repeat" >"$out/driver_$1.txt"
    if [ "$native" = 1 ]; then
        "$target/native/release/regolith" run --out "$out/regolith_native_$1" --force --quiet \
            --repeat "$repeat" "${frame[@]}" >"$out/regolith_native_$1.log" 2>&1
    fi
}

# 4. The authors' networks.
mkdir -p "$models"
for pair in semantic:0 roughness:1; do
    name=${pair%%:*}
    seed=${pair##*:}
    if [ ! -s "$models/${name}64.onnx" ]; then
        log "exporting UNet-64 ($name, random weights, seed $seed)"
        python3 training/export_random.py --features 64 --seed "$seed" --threads 1 \
            --out "$models/${name}64.onnx" >&2
    fi
done

regolith_side before
log "authors' frame: $authors_runs runs after 1 warm-up; load $(cut -d' ' -f1-3 /proc/loadavg)"
t0=$(date +%s.%N)
python3 bench/authors_frame.py "${frame[@]}" --semantic "$models/semantic64.onnx" \
    --roughness "$models/roughness64.onnx" --warmup 1 --runs "$authors_runs" --json "$out/authors.json"
t1=$(date +%s.%N)
regolith_side after
log "done; load $(cut -d' ' -f1-3 /proc/loadavg)"

python3 - "$out" "$machine" "$t0" "$t1" "$repeat" <<'PY'
import json, os, sys
out, machine, t0, t1, repeat = sys.argv[1], sys.argv[2], float(sys.argv[3]), float(sys.argv[4]), int(sys.argv[5])
load = lambda p: json.load(open(os.path.join(out, p)))
authors = load("authors.json")
A = authors["fastest_ms"]

def regolith(name):
    path = os.path.join(out, name, "summary.json")
    if not os.path.exists(path):
        return None
    t = json.load(open(path)).get("timings_ms", {})
    if not isinstance(t.get("total"), (int, float)):
        sys.exit(f"{path}: no timings_ms.total (not a hybrid `regolith run`?)")
    return {k: v for k, v in t.items() if isinstance(v, (int, float))}

runs = {lab: regolith(f"regolith_{lab}") for lab in ("before", "after")}
label = min(runs, key=lambda k: runs[k]["total"])
reg = runs[label]
slower = max(r["total"] for r in runs.values())
natives = [r for r in (regolith("regolith_native_before"), regolith("regolith_native_after")) if r]
native = min(natives, key=lambda t: t["total"]) if natives else None
import re
def driver_median(lab):
    m = re.search(r"median ([0-9.]+) ms", open(os.path.join(out, f"driver_{lab}.txt")).read())
    return float(m.group(1))
reg_median = max(driver_median(lab) for lab in ("before", "after"))

# Comparable stages: (row, the authors' stages, Regolith's stages).
groups = [
    ("weights integrity (CRC)", [], ["integrity"]),
    ("appearance networks", ["preprocess", "semantic_unet", "roughness_unet"], ["appearance"]),
    ("depth to points", ["point_cloud"], ["backproject"]),
    ("normals, slope, Equation 1", ["normals", "slope", "slope_cost"], ["normals"]),
    ("appearance costs, pixel -> cell, grids, projection (+ fill)",
     ["appearance_cost", "geometry_grid", "appearance_projection", "appearance_fill"], ["cells", "aggregate"]),
    ("hybrid fusion", ["hybrid_fusion"], ["fuse"]),
]
def row(name, a_keys, r_keys, t):
    a = sum(A[k] for k in a_keys) if a_keys else None
    present = [k for k in r_keys if k in t]
    return (name, a, sum(t[k] for k in present) if present else None), present
rows, used = [], set()
for g in groups:
    r, present = row(*g, reg)
    rows.append(r)
    used.update(present)
other = {k: v for k, v in reg.items() if k not in used and k != "total"}
if other:
    rows.append(("other Regolith stages: " + ", ".join(sorted(other)), None, sum(other.values())))
a_total, r_total = A["total"], reg["total"]
ratio = a_total / r_total
fmt = lambda x: "-" if x is None else f"{x:,.2f}"
rat = lambda a, r: f"{a / r:,.0f}x" if a is not None and r else "-"
lines = [
    f"Machine: {machine}. Both sides measured in the same run of bench/hybrid_vs_authors.sh, one "
    f"after the other (Regolith before and after the authors; the faster Regolith run, '{label}', "
    f"is compared), single thread, the same 256x256 frame. Fastest frame on each side: Regolith "
    f"of {repeat} (`regolith run --repeat {repeat}`, summary.json timings_ms), the authors' of "
    f"{authors['runs']} after {authors['warmup']} warm-up (medians in result.json).",
    f"Authors: bench/authors_frame.py, onnxruntime {authors['versions']['onnxruntime']}, "
    f"Open3D {authors['versions']['open3d']}, two UNet-64 with random weights (timing only).",
    "",
    "| stage | authors ms | Regolith ms | ratio |",
    "|---|---:|---:|---:|",
]
lines += [f"| {n} | {fmt(a)} | {fmt(r)} | {rat(a, r)} |" for n, a, r in rows]
lines.append(f"| **whole frame** | **{fmt(a_total)}** | **{fmt(r_total)}** | **{ratio:,.1f}x** |")
if native:
    lines.append(f"| appearance networks, Regolith built for this CPU (native) | "
                 f"{fmt(rows[1][1])} | {fmt(native['appearance'])} | {rat(rows[1][1], native['appearance'])} |")
    lines.append(f"| whole frame, Regolith built for this CPU (native) | {fmt(a_total)} | {fmt(native['total'])} | "
                 f"{a_total / native['total']:,.1f}x |")
lines += [
    "",
    f"Target >= 100x: {'met' if ratio >= 100 else 'NOT met'} ({ratio:.1f}x"
    + (f"; {a_total / native['total']:.1f}x built for this CPU" if native else "") + ").",
    f"With the slower Regolith run ({slower:.1f} ms): {a_total / slower:.1f}x. Medians: authors "
    f"{authors['timings_ms']['total']:,.1f} ms, Regolith {reg_median:.1f} ms (hybrid_frame --repeat {repeat}, "
    f"slower of the two runs): {authors['timings_ms']['total'] / reg_median:.1f}x.",
    "Authors' stages (fastest, ms): " + ", ".join(f"{k} {v:,.1f}" for k, v in A.items() if k != "total") + ".",
    f"Not in the authors' whole frame: their appearance node's own pixel-plane projection, "
    f"{A['appearance_node_projection']:,.1f} ms (with it: "
    f"{(a_total + A['appearance_node_projection']) / r_total:.1f}x).",
    "Authors' start-up, not in the frame: " + ", ".join(f"{k} {v:,.0f} ms" for k, v in authors["startup_ms"].items())
    + f"; whole authors' process {t1 - t0:.1f} s.",
    "Regolith runs: " + ", ".join(f"{k} {v['total']:.1f} ms" for k, v in runs.items())
    + ("; native: " + ", ".join(f"{t['total']:.1f} ms" for t in natives) if natives else "") + ".",
]
table = "\n".join(lines)
print(table)
open(os.path.join(out, "table.md"), "w").write(table + "\n")
json.dump({
    "machine": machine, "ratio_whole_frame": ratio, "target_100x_met": ratio >= 100,
    "regolith_compared": label, "regolith_timings_ms": reg, "regolith_runs": runs,
    "regolith_median_ms": reg_median, "ratio_medians": authors["timings_ms"]["total"] / reg_median,
    "regolith_native_runs": natives, "authors": authors, "authors_process_s": t1 - t0,
    "rows": [{"stage": n, "authors_ms": a, "regolith_ms": r} for n, a, r in rows],
}, open(os.path.join(out, "result.json"), "w"), indent=1)
PY
