#!/usr/bin/env bash
# Fine-tuning runs: the float model of run mt8_sqrt_e40 of runs.sh (the shipped default until
# 2026-12-21, runner/models/files/appearance_mt8.onnx at git 1feb44d) as the start
# (train_unet.py --init-onnx, init_from_onnx.py), trained further on frames rendered as
# `regolith sim` renders them (512 -> 256). ft256_e20 is today's default appearance_mt8,
# ft128_e30 the flight-size appearance_mt8_128 (runner/models/README.md).
# Usage: training/finetune.sh DATA_DIR RUNS_DIR [NAME...]   (no NAME: all runs; outputs as runs.sh)
# DATA_DIR is made by: regolith dataset --seed 1 --size 512 --working 256 --out DATA_DIR
# (the training seed of the shipped model, rendered at 512 instead of 1024; 670 frames)
# Runs ft256_near, sand25 and sandedge also need NEAR_DATA, the near-field looks of `regolith sim --near-look`:
# regolith dataset --seed 1 --count 400 --size 512 --working 256 --tilt 45:65 --out NEAR_DATA
set -euo pipefail
export OMP_WAIT_POLICY=PASSIVE
data=${1:?DATA_DIR}; runs=${2:?RUNS_DIR}; shift 2
here=$(cd "$(dirname "$0")" && pwd)
mkdir -p "$runs"
init=${INIT_ONNX:-$runs/mt8_sqrt_e40.onnx}
[ -f "$init" ] || git -C "$here/.." show 1feb44d:runner/models/files/appearance_mt8.onnx > "$init"
only="$*"
# Whether run NAME was asked for (no NAME on the command line: every run).
selected() { [ -z "$only" ] || [[ " $only " == *" $1 "* ]]; }
run() {
    local name=$1; shift
    selected "$name" || return 0
    echo "$(date -u +%H:%M:%S) $name" >&2
    python3 "$here/train_unet.py" --data "$data" --seed 7 --threads 2 --task multitask --features 8 \
        --recipe improved --class-weights sqrt --init-onnx "$init" "$@" \
        --out-onnx "$runs/$name.onnx" --out-pt "$runs/$name.pt" --log-json "$runs/$name.json" \
        > "$runs/$name.log" 2>&1
}
# The RAD750 working size (README "Flight CPUs"): the frames resized to 128x128 by the loader
# (area average for RGB, centre sample for labels), 30 epochs, cosine from 1e-3.
run ft128_e30 --size 128 --epochs 30 --lr 1e-3
# The shipped size, 20 more epochs at a third of the first run's peak learning rate.
run ft256_e20 --size 256 --epochs 20 --lr 1e-3
# The near-field look (regolith sim --near-look 60): ft256_e20 (the default appearance_mt8 of
# git f35e521) trained 12 more epochs on its own frames plus 400 mast views tilted 45-65 deg
# down, cosine from 5e-4, so the mast's travel views are kept while the steep ones are learnt.
if selected ft256_near; then
    near_init=$runs/ft256_e20_shipped.onnx
    [ -f "$near_init" ] || git -C "$here/.." show f35e521:runner/models/files/appearance_mt8.onnx > "$near_init"
    init=$near_init
    run ft256_near --size 256 --epochs 12 --lr 5e-4 --data "${NEAR_DATA:?NEAR_DATA for ft256_near}"
fi
# Cost-sensitive sand (README "Closed loop (measured)"): the default appearance_mt8 (ft256_near,
# git b587301) 6 more epochs on the same frames with sand's loss weight x2.5, cosine from 3e-4.
if selected sand25; then
    sand_init=$runs/ft256_near_shipped.onnx
    [ -f "$sand_init" ] || git -C "$here/.." show b587301:runner/models/files/appearance_mt8.onnx > "$sand_init"
    init=$sand_init
    run sand25 --size 256 --epochs 6 --lr 3e-4 --boost semantic:sand=2.5 --data "${NEAR_DATA:?NEAR_DATA for sand25}"
fi
# Sand edges (README "Closed loop (measured)": the remaining entries are sand-body edges the head
# calls soil): the default appearance_mt8 of git 7f5e07e (sand25) 6 more epochs on the same
# frames, sand's loss weight x2.5 kept and the pixels within 4 px of a sand edge (both sides)
# weighted x3 more (train_unet.py --edge-boost), cosine from 3e-4. Not shipped: edge-band sand
# recall 0.685 -> 0.769 on the test split's travel views, and 17 of 20 traverses either way on
# seed 9, 35 against 37 of 43 on seed 10 (runner/closed_loop/RESULTS.md, 2026-12-25).
if selected sandedge; then
    edge_init=$runs/sand25_shipped.onnx
    [ -f "$edge_init" ] || git -C "$here/.." show 7f5e07e:runner/models/files/appearance_mt8.onnx > "$edge_init"
    init=$edge_init
    run sandedge --size 256 --epochs 6 --lr 3e-4 --boost semantic:sand=2.5 --edge-boost semantic:sand=3 \
        --edge-radius 4 --data "${NEAR_DATA:?NEAR_DATA for sandedge}"
fi
