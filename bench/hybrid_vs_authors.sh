#!/usr/bin/env bash
# Whole hybrid frame: Regolith (core, release, one thread) against the authors' configuration
# (bench/authors_frame.py: two fp32 UNet-64 in onnxruntime, Open3D normals, their Python cost,
# grid and fusion loops, one thread) on the same 256x256 RGB-D frame, in one run; per stage,
# whole frame, ratio, and whether the >= 100x target is met.
#
#   bash bench/hybrid_vs_authors.sh OUT_DIR
#
# 1. Builds `regolith` and the runner example `hybrid_frame` (release).
# 2. The frame: `regolith run --out OUT_DIR/sample` writes the built-in frame as user files
#    (rgb.png, depth.png, camera.json); `hybrid_frame --export-working` downscales them with
#    the core's kernels to the 256x256 working frame both sides then read (OUT_DIR/frame).
# 3. Regolith: `regolith run` on that frame with `--repeat`; when its summary.json has
#    `timings_ms.total` (the hybrid run) that is Regolith's frame. Until then `regolith run`
#    times the geometry half only, and the whole frame comes from `hybrid_frame` (the same
#    core calls: geometry, multitask int8 network, appearance costs, projection, fusion;
#    median of REPEAT after warm-up). Run before and after the authors' side; the slower
#    of the two is the one compared.
# 4. Two random-weight UNet-64 ONNX (training/export_random.py, seeds 0 and 1; timing only),
#    cached in MODELS_DIR (default OUT_DIR/models, about 124 MB each).
# 5. bench/authors_frame.py: median of AUTHORS_RUNS after one warm-up; start-up separately.
# 6. OUT_DIR/table.md and OUT_DIR/result.json.
#
# Environment: REPEAT (Regolith frames, default 20), AUTHORS_RUNS (default 5), MODELS_DIR;
# NATIVE=1 also times hybrid_frame built with -C target-cpu=native (in TARGET/native), the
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
    log "building hybrid_frame with -C target-cpu=native"
    RUSTFLAGS="-C target-cpu=native" CARGO_TARGET_DIR=$target/native \
        cargo build -q --release -p regolith-runner --example hybrid_frame
fi

# 2. The frame.
"$bin" run --out "$out/sample" --force --repeat 1 >"$out/sample.log" 2>&1
src=$(dirname "$(find "$out/sample" -name camera.json | sort | head -n1)")
for f in rgb.png depth.png camera.json; do
    [ -f "$src/$f" ] || { echo "no $f beside the camera file in $out/sample" >&2; exit 1; }
done
"$driver" --rgb "$src/rgb.png" --depth "$src/depth.png" --camera "$src/camera.json" \
    --repeat 1 --warmup 0 --export-working "$out/frame" --json "$out/driver_check.json"
frame=(--rgb "$out/frame/rgb.png" --depth "$out/frame/depth.png" --camera "$out/frame/camera.json")
log "frame: $src -> $out/frame (256x256 working frame)"

regolith_side() { # $1 = label
    log "Regolith ($1): regolith run --repeat $repeat and hybrid_frame; load $(cut -d' ' -f1-3 /proc/loadavg)"
    "$bin" run --out "$out/regolith_$1" --force --repeat "$repeat" "${frame[@]}" >"$out/regolith_$1.log" 2>&1
    "$driver" "${frame[@]}" --repeat "$repeat" --warmup 3 --json "$out/driver_$1.json"
    if [ "$native" = 1 ]; then
        "$target/native/release/examples/hybrid_frame" "${frame[@]}" --repeat "$repeat" --warmup 3 \
            --json "$out/driver_native_$1.json"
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

# Regolith's whole frame: the hybrid `regolith run` once its summary has timings_ms.total,
# else the hybrid_frame driver. Of the runs before and after the authors', the slower.
def regolith(label):
    s = load(f"regolith_{label}/summary.json")
    t = s.get("timings_ms", {})
    if isinstance(t.get("total"), (int, float)):
        flat = {k: v for k, v in t.items() if isinstance(v, (int, float))}
        return "regolith run (hybrid pipeline), summary.json timings_ms", flat, s
    d = load(f"driver_{label}.json")
    return "runner/examples/hybrid_frame (core calls; `regolith run` times only the geometry half today)", d["timings_ms"], s

runs = {lab: regolith(lab) for lab in ("before", "after")}
label = max(runs, key=lambda k: runs[k][1]["total"])
source, reg, summary = runs[label]
geometry_run = {lab: r[2].get("timings_ms", {}).get("stages", {}).get("total_ms") for lab, r in runs.items()}

# Comparable stages: (row, authors' stages, Regolith's candidate keys).
groups = [
    ("appearance networks", ["preprocess", "semantic_unet", "roughness_unet"],
     ["appearance_network", "network", "networks", "appearance_networks", "inference"]),
    ("appearance cost per pixel (+ c_A)", ["appearance_cost"],
     ["appearance_cost", "appearance_fusion", "appearance_costs"]),
    ("depth to points", ["point_cloud"], ["backproject", "backprojection"]),
    ("normals", ["normals"], ["normals"]),
    ("slope", ["slope"], ["slope"]),
    ("Equation 1", ["slope_cost"], ["slope_cost"]),
    ("geometry grid", ["geometry_grid"], ["assign_cells", "aggregate_geometry", "aggregate", "grid", "geometry_grid"]),
    ("appearance projection (+ fill)", ["appearance_projection", "appearance_fill"],
     ["appearance_projection", "projection"]),
    ("hybrid fusion", ["hybrid_fusion"], ["hybrid_fusion", "fusion"]),
    ("weights integrity (CRC)", [], ["integrity_crc", "integrity", "crc"]),
]
used = set()
rows = []
for name, a_keys, r_keys in groups:
    a = sum(authors["timings_ms"][k] for k in a_keys) if a_keys else None
    present = [k for k in r_keys if k in reg and k not in used]
    used.update(present)
    r = sum(reg[k] for k in present) if present else None
    rows.append((name, a, r))
other = {k: v for k, v in reg.items() if k not in used and k != "total"}
if other:
    rows.append(("other Regolith stages: " + ", ".join(sorted(other)), None, sum(other.values())))
a_total, r_total = authors["timings_ms"]["total"], reg["total"]
ratio = a_total / r_total
native = [load(p)["timings_ms"] for p in ("driver_native_before.json", "driver_native_after.json")
          if os.path.exists(os.path.join(out, p))]
native = max(native, key=lambda t: t["total"]) if native else None
fmt = lambda x: "-" if x is None else f"{x:,.2f}"
rat = lambda a, r: f"{a / r:,.0f}x" if a is not None and r else "-"
lines = [
    f"Machine: {machine}. Both sides measured in the same run of bench/hybrid_vs_authors.sh, one "
    f"after the other (Regolith before and after the authors; the slower Regolith run, '{label}', "
    f"is compared), single thread, 256x256 frame. Median per frame: Regolith of {repeat} frames "
    f"after 3 warm-up, the authors' of {authors['runs']} after {authors['warmup']}.",
    f"Regolith: {source}. Authors: bench/authors_frame.py, onnxruntime {authors['versions']['onnxruntime']}, "
    f"Open3D {authors['versions']['open3d']}, two UNet-64 with random weights (timing only).",
    "",
    "| stage | authors ms | Regolith ms | ratio |",
    "|---|---:|---:|---:|",
]
lines += [f"| {n} | {fmt(a)} | {fmt(r)} | {rat(a, r)} |" for n, a, r in rows]
lines.append(f"| **whole frame** | **{fmt(a_total)}** | **{fmt(r_total)}** | **{ratio:,.1f}x** |")
if native:
    lines.append(f"| appearance network, Regolith built for this CPU (native) | "
                 f"{fmt(rows[0][1])} | {fmt(native['appearance_network'])} | {rat(rows[0][1], native['appearance_network'])} |")
    lines.append(f"| whole frame, Regolith built for this CPU (native) | {fmt(a_total)} | {fmt(native['total'])} | "
                 f"{a_total / native['total']:,.1f}x |")
lines += [
    "",
    f"Target >= 100x: {'met' if ratio >= 100 else 'NOT met'} ({ratio:.1f}x"
    + (f"; {a_total / native['total']:.1f}x built for this CPU" if native else "") + ").",
    f"Not in the authors' whole frame: their appearance node's own pixel-plane projection, "
    f"{authors['timings_ms']['appearance_node_projection']:,.1f} ms (with it: "
    f"{(a_total + authors['timings_ms']['appearance_node_projection']) / r_total:.1f}x).",
    "Authors' start-up, not in the frame: " + ", ".join(f"{k} {v:,.0f} ms" for k, v in authors["startup_ms"].items())
    + f"; whole authors' process {t1 - t0:.1f} s.",
    "Geometry half by `regolith run` on the same frame (fastest of its --repeat): "
    + ", ".join(f"{k} {v:.2f} ms" for k, v in geometry_run.items() if v is not None) + ".",
]
table = "\n".join(lines)
print(table)
open(os.path.join(out, "table.md"), "w").write(table + "\n")
json.dump({
    "machine": machine, "ratio_whole_frame": ratio, "target_100x_met": ratio >= 100,
    "regolith_source": source, "regolith_compared": label, "regolith_timings_ms": reg,
    "regolith_runs": {k: v[1] for k, v in runs.items()}, "regolith_native_timings_ms": native, "regolith_geometry_run_fastest_ms": geometry_run,
    "authors": authors, "authors_process_s": t1 - t0,
    "rows": [{"stage": n, "authors_ms": a, "regolith_ms": r} for n, a, r in rows],
}, open(os.path.join(out, "result.json"), "w"), indent=1)
PY
