"""Accuracy of saved int8 predictions by range (depth) band, and by lighting (low sun below 15
deg elevation, heavy haze above 0.015 /m, the rest; from meta/NNNN.json), and of sand within
--edge-radius pixels of a true sand edge against the rest (where the closed loop's entries are):
where each task fails.

Reads a dataset (depth/NNNN.png, 16-bit mm; semantic/ and roughness/ labels) and the
predictions that `regolith eval --save-predictions` wrote (predictions/TASK_NNNN.png), and
prints per range band the labelled share, pixel accuracy and per-class recall.

  python3 training/by_range.py --data /work/data/sim670 --eval /tmp/eval_test [--json OUT.json]
"""
import argparse
import glob
import json
import os

import numpy as np
from PIL import Image

import datasets

BANDS_M = [(0, 3), (3, 6), (6, 10), (10, 20), (20, 1e9)]
NAMES = {"semantic": ["soil", "bedrock", "sand", "big_rock"], "roughness": ["LV0", "LV1", "LV2", "LV3"]}


def saved_frames(a, task):
    """(frame id, int8 prediction, label) of every saved prediction of `task`, as int64 maps."""
    for p in sorted(glob.glob(os.path.join(a.eval, "predictions", f"{task}_[0-9][0-9][0-9][0-9].png"))):
        fid = os.path.basename(p)[len(task) + 1:-4]
        pred = np.asarray(Image.open(p)).astype(np.int64)
        lab = np.asarray(Image.open(os.path.join(a.data, task, fid + ".png"))).astype(np.int64)
        yield fid, pred, lab


def lighting_group(meta):
    l = meta["lighting"]
    if l["sun_elevation_deg"] < 15:
        return "low sun (< 15 deg)"
    if l["haze"] > 0.015:
        return "heavy haze (> 0.015 /m)"
    return "other"


def by_lighting(a, task):
    conf = {}
    for fid, pred, lab in saved_frames(a, task):
        g = lighting_group(json.load(open(os.path.join(a.data, "meta", fid + ".json"))))
        m = lab != 255
        c, n = conf.get(g, (np.zeros((4, 4), np.int64), 0))
        conf[g] = (c + np.bincount(lab[m] * 4 + pred[m], minlength=16).reshape(4, 4), n + 1)
    rows = {}
    for g, (c, n) in sorted(conf.items()):
        tp = np.diag(c).astype(np.float64)
        union = c.sum(0) + c.sum(1) - np.diag(c)
        iou = [tp[k] / union[k] for k in range(4) if union[k] > 0]
        rows[g] = {"frames": n, "pixel_accuracy": float(tp.sum() / c.sum()), "miou": float(np.mean(iou))}
        print(f"{task:9s} {g:24s} {n:4d} frames  acc {rows[g]['pixel_accuracy']:.3f}  mIoU {rows[g]['miou']:.3f}")
    return rows


def by_sand_edge(a, radius):
    """Sand recall and precision (semantic head) in the band within `radius` pixels of a true
    sand edge, both sides (datasets.edge_band), and away from it."""
    sand = NAMES["semantic"].index("sand")
    n = {k: np.zeros(3, np.int64) for k in ("edge", "away")}  # true sand called sand, missed, false sand
    for _, pred, lab in saved_frames(a, "semantic"):
        band = datasets.edge_band(lab[None].astype(np.uint8), sand, radius)[0]
        labelled = lab != datasets.IGNORE
        for k, m in (("edge", band), ("away", labelled & ~band)):
            t, p = (lab == sand) & m, (pred == sand) & m
            n[k] += [np.sum(t & p), np.sum(t & ~p), np.sum(~t & p)]
    rows = {}
    for k, (tp, fn, fp) in n.items():
        rows[k] = {"sand_pixels": int(tp + fn), "recall": float(tp / (tp + fn)) if tp + fn else None,
                   "precision": float(tp / (tp + fp)) if tp + fp else None}
        r, pr = rows[k]["recall"], rows[k]["precision"]
        print(f"semantic  sand {k:4s} (edge band {radius} px) {tp + fn:9d} sand pixels  recall "
              f"{'-' if r is None else f'{r:.3f}'}  precision {'-' if pr is None else f'{pr:.3f}'}")
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", required=True)
    ap.add_argument("--eval", required=True)
    ap.add_argument("--json", default=None)
    ap.add_argument("--edge-radius", type=int, default=4,
                    help="half-width in pixels of the sand-edge band (train_unet.py --edge-boost's)")
    a = ap.parse_args()
    out = {}
    for task in ("semantic", "roughness"):
        conf = np.zeros((len(BANDS_M), 4, 4), np.int64)
        for fid, pred, lab in saved_frames(a, task):
            depth = np.asarray(Image.open(os.path.join(a.data, "depth", fid + ".png"))).astype(np.float64) / 1000.0
            ok = (lab != 255) & (depth > 0)
            for b, (lo, hi) in enumerate(BANDS_M):
                m = ok & (depth >= lo) & (depth < hi)
                conf[b] += np.bincount(lab[m] * 4 + pred[m], minlength=16).reshape(4, 4)
        rows = []
        total = conf.sum()
        for b, (lo, hi) in enumerate(BANDS_M):
            c = conf[b]
            n = c.sum()
            if n == 0:
                continue
            recall = {NAMES[task][k]: (float(c[k, k] / c[k].sum()) if c[k].sum() else None) for k in range(4)}
            share = {NAMES[task][k]: float(c[k].sum() / n) for k in range(4)}
            rows.append({"range_m": [lo, hi if hi < 1e9 else None], "pixel_share": float(n / total),
                         "pixel_accuracy": float(np.trace(c) / n), "recall": recall, "label_share": share})
            print(f"{task:9s} {lo:>4.0f}-{'' if hi >= 1e9 else f'{hi:.0f}':>3s} m  {100 * n / total:5.1f} % of pixels  "
                  f"acc {np.trace(c) / n:.3f}  recall " + " ".join(
                      f"{k}={'-' if v is None else f'{v:.2f}'}" for k, v in recall.items()))
        out[task] = rows
        out[task + "_by_lighting"] = by_lighting(a, task)
    out["sand_edge"] = by_sand_edge(a, a.edge_radius)
    if a.json:
        json.dump(out, open(a.json, "w"), indent=1)


if __name__ == "__main__":
    main()
