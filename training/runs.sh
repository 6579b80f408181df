#!/usr/bin/env bash
# The training runs behind the shipped models and the README's tables, in the order they were run.
# Usage: training/runs.sh DATA_DIR RUNS_DIR [NAME...]   (no NAME: all runs; each writes
# RUNS_DIR/NAME.onnx, NAME.json (recipe, per-epoch validation, final metrics), NAME.pt, NAME.log)
# DATA_DIR is made by: regolith dataset --seed 1 --out DATA_DIR   (670 frames, 1024 -> 256)
set -euo pipefail
# OpenMP threads that spin while waiting collapse under a shared CPU (measured: 10 s per UNet-8
# step with 2 spinning threads beside a compile, 1.8 s with passive waiting).
export OMP_WAIT_POLICY=PASSIVE
data=${1:?DATA_DIR}; runs=${2:?RUNS_DIR}; shift 2
here=$(cd "$(dirname "$0")" && pwd)
mkdir -p "$runs"
run() {
    local name=$1; shift
    if [ -n "$only" ] && [[ " $only " != *" $name "* ]]; then return; fi
    echo "$(date -u +%H:%M:%S) $name" >&2
    python3 "$here/train_unet.py" --data "$data" --seed 7 --threads 2 "$@" \
        --out-onnx "$runs/$name.onnx" --out-pt "$runs/$name.pt" --log-json "$runs/$name.json" \
        > "$runs/$name.log" 2>&1
}
only="$*"
# The likely shipped net: improved recipe, multitask, width 8, the paper's 15 epochs.
run mt8_improved   --task multitask --features 8  --recipe improved --epochs 15
# The paper's recipe (the baseline), on the multitask net.
run mt8_paper      --task multitask --features 8  --recipe paper
# The improved recipe with square-root class weights (the inverse-frequency weights are 35x and
# 150x the common class for big rock and LV3).
run mt8_sqrt       --task multitask --features 8  --recipe improved --epochs 15 --class-weights sqrt
# The shipped net: the best of the above (square-root weights), trained longer.
run mt8_sqrt_e40   --task multitask --features 8  --recipe improved --epochs 40 --class-weights sqrt
# One net per task under the paper's recipe (the paper's own architecture).
run sem8_paper     --task semantic  --features 8  --recipe paper
run rough8_paper   --task roughness --features 8  --recipe paper
# Width 8 against width 16 at the same short budget (5 epochs; a width-16 step takes about 3x as long).
run mt8_sqrt_e5    --task multitask --features 8  --recipe improved --epochs 5 --class-weights sqrt
run mt16_sqrt_e5   --task multitask --features 16 --recipe improved --epochs 5 --class-weights sqrt
