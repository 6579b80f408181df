"""Accuracy against MACs for the training runs (the JSON logs of train_unet.py).

Each point is one appearance configuration: a multitask net (its own MACs), or a pair of
single-task nets joined with `--pair SEM.json ROUGH.json` (MACs summed: both run per frame).
Validation mIoU per task, at the end of each run.

  python3 training/plot_sweep.py --runs RUNS_DIR/*.json --pair RUNS/sem8_paper.json RUNS/rough8_paper.json \
      --out models/accuracy_vs_macs.png
"""
import argparse
import json
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def label(log):
    epochs = log["steps_done"] / (log["steps_scheduled"] / log["settings"]["epochs"])
    w = log["settings"].get("class_weights", "inverse")
    return f"UNet-{log['features']} {log['recipe']}, {w} weights, {epochs:.0f} ep"


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", nargs="+", required=True)
    ap.add_argument("--pair", nargs=2, action="append", default=[], metavar=("SEM", "ROUGH"))
    ap.add_argument("--split", default="val")
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    points = []  # (name, macs, {task: miou})
    for p in a.runs:
        log = json.load(open(p))
        if log["task"] == "multitask" and a.split in log:
            points.append((label(log), log["macs_256"], {t: log[a.split][t]["miou"] for t in log[a.split]}))
    for s, r in a.pair:
        ls, lr = json.load(open(s)), json.load(open(r))
        if a.split in ls and a.split in lr:
            points.append((f"two nets UNet-{ls['features']} {ls['recipe']}, 15 ep", ls["macs_256"] + lr["macs_256"],
                           {"semantic": ls[a.split]["semantic"]["miou"], "roughness": lr[a.split]["roughness"]["miou"]}))
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for ax, task in zip(axes, ("semantic", "roughness")):
        for name, mac, m in points:
            if m.get(task) is None:
                continue
            ax.scatter(mac / 1e9, m[task], s=40)
            ax.annotate(name, (mac / 1e9, m[task]), fontsize=7, xytext=(4, 3), textcoords="offset points")
        ax.set_xlabel("multiply-accumulates per 256x256 frame (G)")
        ax.set_ylabel(f"{a.split} mIoU")
        ax.set_title(f"{task}")
        ax.grid(alpha=0.3)
    fig.suptitle("Appearance networks: accuracy against compute (float, Regolith synthetic set)")
    fig.tight_layout()
    os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
    fig.savefig(a.out, dpi=110)
    for name, mac, m in points:
        print(f"{name}: {mac / 1e6:.0f} M MACs, " + ", ".join(f"{t} {v:.4f}" for t, v in m.items() if v is not None))


if __name__ == "__main__":
    main()
