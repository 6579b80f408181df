#!/usr/bin/env bash
# The training runs behind the shipped models and the README's tables, in the order they were run.
# Usage: training/runs.sh DATA_DIR RUNS_DIR [NAME...]   (no NAME: all runs; each writes
# RUNS_DIR/NAME.onnx, NAME.json (recipe, per-epoch validation, final metrics), NAME.pt, NAME.log)
# DATA_DIR is made by: regolith dataset --seed 1 --out DATA_DIR   (670 frames, 1024 -> 256)
set -euo pipefail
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
# The likely shipped net: improved recipe, multitask, width 8.
run mt8_improved   --task multitask --features 8  --recipe improved --epochs 20
# The paper's recipe (baselines): one task per net, and the multitask net.
run sem8_paper     --task semantic  --features 8  --recipe paper
run mt8_paper      --task multitask --features 8  --recipe paper
# Width 16 under the improved recipe, fewer epochs (2.8 s per step on 2 cores).
run mt16_improved  --task multitask --features 16 --recipe improved --epochs 8
run rough8_paper   --task roughness --features 8  --recipe paper
