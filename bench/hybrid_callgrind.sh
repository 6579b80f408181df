#!/usr/bin/env bash
# Instructions per whole hybrid frame in the core, a repeatable figure: one frame under
# valgrind's callgrind, counting only the per-frame call (`--toggle-collect` on
# `process_frame` of runner/examples/hybrid_frame.rs, which is one
# `regolith_core::pipeline::Pipeline::process` call with `regolith run`'s defaults and the
# shipped multitask model); reading the frame, building the pipeline and allocating are not
# counted. Prints Ir per frame and the inclusive Ir of each stage function
# (callgrind_annotate --inclusive=yes); a stage the compiler inlined into
# `Pipeline::process_observed` is shown as inlined, its Ir counted in the frame's.
#
#   bash bench/hybrid_callgrind.sh [OUT_DIR]
#
# The frame: the built-in simulated frame (`regolith run` writes it as user files), or
# FRAME_DIR=DIR with rgb.png, depth.png, camera.json. Release profile, default target
# features. Needs valgrind (Debian: apt-get install valgrind).
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-$(mktemp -d /tmp/hybrid_callgrind.XXXXXX)}
mkdir -p "$out"
cargo build -q --release -p regolith-runner --bin regolith --example hybrid_frame
target=$(cargo metadata --format-version 1 --no-deps | python3 -c 'import json,sys;print(json.load(sys.stdin)["target_directory"])')
driver=$target/release/examples/hybrid_frame
if [ -n "${FRAME_DIR:-}" ]; then
    src=$FRAME_DIR
else
    "$target/release/regolith" run --out "$out/sample" --force --repeat 1 >"$out/sample.log" 2>&1
    src=$(dirname "$(find "$out/sample" -name camera.json | sort | head -n1)")
fi
valgrind --tool=callgrind --callgrind-out-file="$out/callgrind.out" '--toggle-collect=*process_frame*' \
    "$driver" --rgb "$src/rgb.png" --depth "$src/depth.png" --camera "$src/camera.json" \
    2>"$out/valgrind.log" | tee "$out/frame.txt"
callgrind_annotate --inclusive=yes --threshold=100 "$out/callgrind.out" >"$out/annotate.txt" 2>/dev/null
python3 - "$out/annotate.txt" <<'PY'
import re, sys
text = open(sys.argv[1]).read()
total = int(re.search(r"^\s*([\d,]+) .*PROGRAM TOTALS", text, re.M).group(1).replace(",", ""))
incl = {}
for m in re.finditer(r"^\s*([\d,]+) \([^)]*\)\s+[^:\s]*:(.+?)(?: \[[^\]]*\])?$", text, re.M):
    name = m.group(2)
    incl[name] = max(incl.get(name, 0), int(m.group(1).replace(",", "")))
# Stage functions (inclusive Ir; a generic function's instances summed under its name).
stages = [
    ("Pipeline::process_observed (the frame)", "regolith_core::pipeline::process::<impl regolith_core::pipeline::config::Pipeline>::process_observed"),
    ("  weights integrity (CRC)", "regolith_core::model::blob::ModelView::verify_crc"),
    ("  appearance network (int8 multitask UNet-8)", "regolith_core::model::engine::run"),
    ("    3x3 convolutions", "regolith_core::nn::conv::conv2d"),
    ("    2x2 transposed convolutions", "regolith_core::nn::upconv::transpose_conv_2x2"),
    ("    max-pool", "regolith_core::nn::pool::max_pool_2x2"),
    ("    heads (argmax, confidence)", "regolith_core::nn::head::argmax_confidence"),
    ("  back-projection", "regolith_core::backproject::backproject"),
    ("  normals, slope, Equation 1", "regolith_core::normals::for_each_normal"),
    ("    eigen-solver", "regolith_core::eigen::smallest_eigenvector"),
    ("  pixel -> cell", "regolith_core::grid::assign_cells"),
    ("  appearance costs into 3 grids", "regolith_core::grid::aggregate_iter"),
    ("  slope cost into the geometry grid", "regolith_core::grid::aggregate"),
    ("  c_H", "regolith_core::fusion::fuse_maps"),
]
def find(fn):
    hits = [v for k, v in incl.items() if k == fn or k.startswith(fn + "<") or k.startswith(fn + "::<")]
    return sum(hits) if hits else None
print(f"Ir per frame (process_frame): {total:,}")
w = max(len(s) for s, _ in stages)
for label, fn in stages:
    v = find(fn)
    share = f"{100 * v / total:5.1f} %" if v else ""
    print(f"  {label.ljust(w)}  {'(inlined or absent)' if v is None else f'{v:>14,}'}  {share}")
PY
echo "callgrind output: $out/callgrind.out (annotated: $out/annotate.txt)"
