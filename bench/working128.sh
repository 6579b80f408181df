#!/usr/bin/env bash
# The RAD750 budget at a 128x128 working size: a float model quantized for a 128x128 input,
# its held-out accuracy next to the shipped 256 blob's on the same scenes, and the whole
# hybrid frame's PowerPC 750 instructions (bench/flight_cpu.sh with FLIGHT_BLOB).
#
#   bash bench/working128.sh [OUT_DIR]
#   ONNX128=runs/ft128_e30.onnx bash bench/working128.sh [OUT_DIR]
#
# ONNX128: the float model to quantize (default: the shipped default runner/models/files/
# appearance_mt8.onnx, trained at 256, i.e. no retraining; the README's "requantized" row is
# the previous default, `git show 1feb44d:runner/models/files/appearance_mt8.onnx`; the shipped
# flight-size model is runner/models/files/appearance_mt8_128.onnx, fine-tuned at 128).
#
# OUT_DIR (default: a new /tmp/working128.XXXXXX) gets:
#   calib128/          35 frames of the training seed (dataset --seed 1, shard 1 of 17) at 128
#   heldout128/, heldout256/   the held-out set (dataset --seed 90001 --count 120) at both sizes
#   blob128.rgm                the blob, and its regolith-quant log
#   eval128/, eval256/         regolith eval (int8 and float) on the held-out set
#   flight/                    bench/flight_cpu.sh (PowerPC, geometry / network / frame at 128)
#   summary.txt                the figures the README quotes
# About 20 min on 2 shared cores (most of it rendering). The closed loop at 128 is
# `regolith sim ... --render-size 512 --working-size 128 --model OUT/blob128.rgm`
# (README, "Flight CPUs").
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-$(mktemp -d /tmp/working128.XXXXXX)}
mkdir -p "$out"
out=$(cd "$out" && pwd)
cargo build -q --release --workspace
bin=target/release/regolith
quant=target/release/regolith-quant
onnx=runner/models/files/appearance_mt8.onnx
shipped=runner/models/files/appearance_mt8.rgm
onnx128=${ONNX128:-$onnx}

# Calibration from the training seed only; the held-out seed is never seen by the quantizer.
[ -d "$out/calib128/rgb" ] ||
    "$bin" dataset --seed 1 --working 128 --shard 1/17 --out "$out/calib128" --quiet
for ws in 128 256; do
    [ -f "$out/heldout$ws/splits.json" ] ||
        "$bin" dataset --seed 90001 --count 120 --working "$ws" --out "$out/heldout$ws" --quiet
done
"$quant" --onnx "$onnx128" --calib "$out/calib128/rgb" --out "$out/blob128.rgm" \
    >"$out/quant.log" 2>&1
"$bin" eval --data "$out/heldout128" --split all --model "$out/blob128.rgm" \
    --onnx "$onnx128" --out "$out/eval128" --quiet --force
"$bin" eval --data "$out/heldout256" --split all --model "$shipped" --onnx "$onnx" \
    --out "$out/eval256" --quiet --force
FLIGHT_VARIANTS=${FLIGHT_VARIANTS:-ppc} FLIGHT_WORKLOADS="geometry shipped frame" \
    FLIGHT_BLOB="$out/blob128.rgm" bash bench/flight_cpu.sh "$out/flight"

python3 - "$out" "$onnx128" <<'PY' | tee "$out/summary.txt"
import json, sys
out = sys.argv[1]
print(f"128x128 blob quantized from {sys.argv[2]}")
for ws in (256, 128):
    m = json.load(open(f"{out}/eval{ws}/metrics.json"))
    i = m["int8"]
    print(f"{ws}x{ws}: frames {m['frames']}, semantic mIoU {i['semantic']['miou']:.3f} "
          f"(sand IoU {i['semantic']['iou']['sand']:.3f}), roughness mIoU {i['roughness']['miou']:.3f}, "
          f"c_A mean |error| {m['appearance_cost_mad']['int8']['c_A']:.3f}")
for line in open(f"{out}/flight/counts.tsv"):
    print("flight:", line.rstrip("\n"))
PY
