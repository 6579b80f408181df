#!/usr/bin/env bash
# Geometry path of the Regolith core (single thread) against Open3D's normal estimation
# (radius 0.1 m, max_nn 30, oriented to +Z) on the same 256x256 organised cloud, in one run,
# interleaved so machine load hits both alike. Also reports working memory and stack.
#   bash bench/geometry_vs_open3d.sh [OUT_DIR]
# Needs: cargo; python3 with numpy and open3d (pip install numpy open3d; Debian libgomp1,
# libusb-1.0-0 for Open3D's wheel).
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-out/bench}
mkdir -p "$out"
cargo build -q --release -p regolith-runner
bin=target/release/regolith
machine="$(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ *//')"
echo "machine: $machine; load: $(cut -d' ' -f1-3 /proc/loadavg)"
core_ms=()
o3d1_ms=()
o3d2_ms=()
for round in 1 2 3; do
  $bin run --geometry-only --out "$out/frame" --repeat 30 >/dev/null 2>&1
  core_ms+=("$(python3 -c "import json;print(json.load(open('$out/frame/summary.json'))['timings_ms']['stages']['total_ms'])")")
  o3d1_ms+=("$(python3 bench/open3d_normals.py "$out/frame" --runs 3 --threads 1 | python3 -c "import json,sys;print(json.load(sys.stdin)['fastest_ms'])")")
  o3d2_ms+=("$(python3 bench/open3d_normals.py "$out/frame" --runs 3 --threads 2 > "$out/open3d.json"; python3 -c "import json;print(json.load(open('$out/open3d.json'))['fastest_ms'])")")
done
python3 - "$out" "${core_ms[*]}" "${o3d1_ms[*]}" "${o3d2_ms[*]}" "$machine" <<'PY'
import json, sys
out, core, o1, o2, machine = sys.argv[1], *[list(map(float, a.split())) for a in sys.argv[2:5]], sys.argv[5]
s = json.load(open(f"{out}/frame/summary.json"))
o3d = json.load(open(f"{out}/open3d.json"))
c, a, b = min(core), min(o1), min(o2)
res = {
    "machine": machine,
    "regolith_geometry_path_ms": c,
    "open3d_normals_1_thread_ms": a,
    "open3d_normals_2_threads_ms": b,
    "speedup_vs_open3d_1_thread": a / c,
    "speedup_vs_open3d_2_threads": b / c,
    "regolith_stages_ms_last_round": s["timings_ms"]["stages"],
    "memory_bytes": s["memory_bytes"],
    "open3d_slope_vs_regolith_deg": o3d["slope_diff_vs_core_deg"],
    "open3d_slope_error_vs_truth_deg": o3d.get("open3d_slope_error_vs_truth_deg"),
    "regolith_slope_error_vs_truth_deg": s["slope_error_deg"]["all_known_pixels"],
    "rounds": {"regolith_ms": core, "open3d_1t_ms": o1, "open3d_2t_ms": o2},
}
json.dump(res, open(f"{out}/bench.json", "w"), indent=1)
print(json.dumps(res, indent=1))
PY
echo "--- peak stack on the host: smallest thread stack that completes the geometry path"
for b in 16384 65536; do
  if $bin probe-stack --bytes $b >/dev/null 2>&1; then echo "completes on a $b-byte thread stack (glibc's minimum is 16384)"; break; fi
done
echo "--- stack frames for Cortex-M7 (compiler figures)"
bash bench/stack_sizes.sh || echo "(needs the nightly toolchain; skipped)"
