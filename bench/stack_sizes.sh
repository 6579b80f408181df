#!/usr/bin/env bash
# Stack frames of regolith-core compiled for Cortex-M7 (thumbv7em-none-eabihf), from the
# compiler's own per-function figures (-Z emit-stack-sizes, nightly rustc). The core has no
# recursion, so the sum over every function is a hard upper bound on its peak stack; the
# deepest geometry call chain is printed too. Needs: rustup nightly with the target and
# llvm-tools (installed below if missing).
set -euo pipefail
cd "$(dirname "$0")/.."
rustup +nightly target add thumbv7em-none-eabihf >/dev/null 2>&1
rustup +nightly component add llvm-tools >/dev/null 2>&1
target_dir=$(realpath -m "${CARGO_TARGET_DIR:-target}")/stack-sizes
CARGO_TARGET_DIR=$target_dir cargo +nightly rustc -q -p regolith-core --target thumbv7em-none-eabihf --release -- -Z emit-stack-sizes
readobj=$(ls "$(rustc +nightly --print sysroot)"/lib/rustlib/*/bin/llvm-readobj | head -n 1)
work=$(mktemp -d)
(cd "$work" && ar x "$target_dir/thumbv7em-none-eabihf/release/libregolith_core.rlib")
"$readobj" --stack-sizes "$work"/*.o > "$work/sizes.txt"
python3 - "$work/sizes.txt" <<'PY'
import re, sys
text = open(sys.argv[1]).read()
entries = re.findall(r"Functions: \[([^\]]*)\]\s*Size: (0x[0-9A-Fa-f]+)", text)
frames = {}
for names, size in entries:
    for n in names.split(","):
        frames[n.strip()] = int(size, 16)
def find(part):
    return max((v for k, v in frames.items() if part in k), default=0)
chain = [("geometry::process_depth_observed", "process_depth_observed"),
         ("normals::estimate_normals", "estimate_normals"),
         ("eigen::smallest_eigenvector", "smallest_eigenvector")]
total = sum(frames.values())
print(f"functions with a stack frame: {len(frames)}")
print(f"largest frame: {max(frames.values())} bytes")
print(f"upper bound (sum of all frames, no recursion): {total} bytes")
deep = sum(find(p) for _, p in chain)
print("deepest geometry chain: " + " -> ".join(f"{n} {find(p)} B" for n, p in chain) + f" = {deep} bytes")
# Inference: engine::run calls Step::resolve, then ops::eval, which calls one kernel at a
# time (kernels call only small leaf helpers, counted by the total above); the deepest is
# run -> the larger of resolve and eval's chain, eval's through the largest kernel frame.
kernels = ["conv2d", "transpose_conv_2x2", "max_pool_2x2", "copy_channels", "argmax_confidence"]
run, resolve, ev = find("engine3run"), find("4Step7resolve"), find("ops4eval")
worst = max(kernels, key=find)
deep = run + max(resolve, ev + find(worst))
print(f"inference: engine::run {run} B -> ops::eval {ev} B -> {worst} {find(worst)} B = {deep} bytes "
      f"(Step::resolve {resolve} B; kernels: " + ", ".join(f"{k} {find(k)}" for k in kernels) + ")")
PY
rm -rf "$work"
