"""Train the seed-topology UNet (one task, or the multitask net with two heads) on one or more
dataset roots (Regolith or AI4Mars layout, see datasets.py) and export it to ONNX.

Recipes (every field can be overridden by its own flag):
  paper     the paper's Section 2.1: Adam, 15 epochs, LR 1e-3 times 0.7 every two epochs, Weighted
            Cross Entropy with inverse-frequency weights, full 256x256 frames scaled by 1/255, no
            augmentation (the paper names none), batch 8 (the paper does not give one).
  improved  AdamW (weight decay 1e-4), cosine LR from 3e-3 with a 50-step warm-up, 30 epochs,
            augmentations: horizontal flips, exposure and gamma, dust haze.

Example (the shipped multitask model; see models/README.md for the exact commands):
  python3 training/train_unet.py --data /work/data/sim670 --task multitask --features 8 \
      --recipe improved --seed 7 --out-onnx /tmp/mt8.onnx --log-json /tmp/mt8_log.json
"""
import argparse
import json
import math
import os
import sys
import time

import numpy as np
import torch
import torch.nn as nn

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import datasets  # noqa: E402
import init_from_onnx  # noqa: E402
from unet import UNet, export_onnx, macs, ort_vs_torch  # noqa: E402

CLASS_NAMES = {
    "semantic": ["soil", "bedrock", "sand", "big_rock"],
    "roughness": ["LV0", "LV1", "LV2", "LV3"],
}
TASK_HEADS = {
    "semantic": (("semantic", 4),),
    "roughness": (("roughness", 4),),
    "multitask": (("semantic", 4), ("roughness", 4)),
}
RECIPES = {
    "paper": dict(optimizer="adam", lr=1e-3, schedule="step", epochs=15, augment="none", batch=8, weight_decay=0.0,
                  class_weights="inverse"),
    "improved": dict(optimizer="adamw", lr=3e-3, schedule="cosine", epochs=30, augment="full", batch=8,
                     weight_decay=1e-4, class_weights="inverse"),
}
# Dusty Martian sky colour (linear RGB in [0, 1]) that haze blends toward, before jitter.
HAZE_SKY = (0.78, 0.62, 0.50)


def to_input(rgb_u8):
    """(N, H, W, 3) u8 numpy -> (N, 3, H, W) float in [0, 1]: the paper's 1/255 scaling."""
    return torch.from_numpy(rgb_u8).permute(0, 3, 1, 2).float() / 255.0


def augment(x, labels, rng, mode):
    """Augments a batch in place of copies. `labels`: {task: (N, H, W) int64 tensor}."""
    if mode == "none":
        return x, labels
    n = x.shape[0]
    flip = rng.random(n) < 0.5
    if flip.any():
        idx = torch.from_numpy(np.nonzero(flip)[0])
        x[idx] = x[idx].flip(-1)
        for t in labels:
            labels[t][idx] = labels[t][idx].flip(-1)
    if mode == "flip":
        return x, labels
    gain = torch.from_numpy(rng.uniform(0.75, 1.3, n)).float().view(n, 1, 1, 1)
    gamma = torch.from_numpy(np.exp(rng.uniform(np.log(0.8), np.log(1.25), n))).float().view(n, 1, 1, 1)
    x = (x * gain).clamp(0, 1) ** gamma
    # Haze: more toward the top of the frame (farther ground), amount up to 0.4, in 40 % of frames.
    h = x.shape[2]
    ramp = torch.linspace(1.0, 0.2, h).view(1, 1, h, 1)
    amount = torch.from_numpy(np.where(rng.random(n) < 0.4, rng.uniform(0.05, 0.4, n), 0.0)).float().view(n, 1, 1, 1)
    sky = torch.tensor(HAZE_SKY).view(1, 3, 1, 1) * torch.from_numpy(rng.uniform(0.85, 1.15, (n, 1, 1, 1))).float()
    a = amount * ramp
    x = x * (1 - a) + sky.clamp(0, 1) * a
    # The core sees u8 pixels: train on the same 1/255 grid.
    return (x * 255).round().clamp(0, 255) / 255, labels


@torch.no_grad()
def confusion(net, rgb, labels, tasks, batch=8):
    net.eval()
    conf = {t: torch.zeros(4, 4, dtype=torch.int64) for t in tasks}
    for s in range(0, rgb.shape[0], batch):
        out = net.split(net(to_input(rgb[s:s + batch])))
        for t in tasks:
            y = torch.from_numpy(labels[t][s:s + batch].astype(np.int64))
            pred = out[t].argmax(1)
            m = y != datasets.IGNORE
            conf[t] += torch.bincount(y[m] * 4 + pred[m], minlength=16).reshape(4, 4)
    return conf


def metrics_of(conf, task):
    """Pixel accuracy, per-class IoU (None for a class absent from truth and prediction) and
    their mean over the classes that are present, from an accumulated confusion matrix."""
    tp = conf.diag().double()
    union = (conf.sum(0) + conf.sum(1) - conf.diag()).double()
    iou = {n: (float(tp[c] / union[c]) if union[c] > 0 else None) for c, n in enumerate(CLASS_NAMES[task])}
    present = [v for v in iou.values() if v is not None]
    total = conf.sum()
    return {
        "pixel_accuracy": float(tp.sum() / total) if total > 0 else None,
        "miou": float(np.mean(present)) if present else None,
        "iou": iou,
        "confusion_rows_true_cols_pred": conf.tolist(),
    }


def evaluate(net, rgb, labels, tasks):
    conf = confusion(net, rgb, labels, tasks)
    return {t: metrics_of(conf[t], t) for t in tasks}


def fmt(m):
    return " ".join(f"{t}: acc {v['pixel_accuracy']:.4f} mIoU {v['miou']:.4f}" for t, v in m.items()
                    if v["pixel_accuracy"] is not None)


def lr_lambda(schedule, steps, steps_per_epoch):
    if schedule == "step":
        # The paper: decreased by 30 % every two epochs.
        return lambda s: 0.7 ** ((s // steps_per_epoch) // 2)
    warm = min(50, steps // 10 + 1)
    return lambda s: (s + 1) / warm if s < warm else 0.5 * (1 + math.cos(math.pi * (s - warm) / max(1, steps - warm)))


def edge_weighted_loss(logits, y, class_w, edges, radius):
    """Weighted Cross Entropy as nn.CrossEntropyLoss(weight=class_w) computes it (the sum of
    class_w[y] * nll over labelled pixels, divided by the sum of class_w[y]), with each pixel in a
    class's edge band (datasets.edge_band, on the labels after augmentation) also weighted by that
    class's factor; a pixel in two bands takes the larger. With no band it equals crit(logits, y)."""
    yn = y.numpy()
    pix = np.ones(yn.shape, np.float32)
    for c, f in edges:
        pix = np.where(datasets.edge_band(yn, c, radius), np.maximum(pix, f), pix)
    pix = torch.from_numpy(pix)
    valid = y != datasets.IGNORE
    yc = torch.where(valid, y, torch.zeros_like(y))
    nll = nn.functional.cross_entropy(logits, yc, reduction="none")
    w = class_w[yc] * valid.float() * pix
    return (w * nll).sum() / w.sum().clamp_min(1e-12)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", action="append", required=True,
                    help="dataset root (Regolith or AI4Mars layout); repeat to train on several")
    ap.add_argument("--task", choices=sorted(TASK_HEADS), default="semantic")
    ap.add_argument("--features", type=int, default=8)
    ap.add_argument("--recipe", choices=sorted(RECIPES), default="paper")
    ap.add_argument("--epochs", type=float, default=None)
    ap.add_argument("--batch", type=int, default=None)
    ap.add_argument("--lr", type=float, default=None, help="starting (step) or peak (cosine) learning rate")
    ap.add_argument("--schedule", choices=["step", "cosine"], default=None)
    ap.add_argument("--optimizer", choices=["adam", "adamw"], default=None)
    ap.add_argument("--weight-decay", type=float, default=None)
    ap.add_argument("--augment", choices=["none", "flip", "full"], default=None)
    ap.add_argument("--class-weights", choices=["inverse", "sqrt", "none"], default=None,
                    help="inverse: proportional to 1 / class share (the paper); sqrt: to 1 / sqrt(share); none: plain CE")
    ap.add_argument("--boost", action="append", default=[], metavar="TASK:CLASS=FACTOR",
                    help="multiply one class's loss weight, e.g. semantic:sand=2.5 (cost-sensitive: a missed sand "
                         "patch costs the rover an entry, a false one a detour); repeatable")
    ap.add_argument("--edge-boost", action="append", default=[], metavar="TASK:CLASS=FACTOR",
                    help="multiply the loss of the pixels within --edge-radius of CLASS's edge (both sides) by "
                         "FACTOR, e.g. semantic:sand=3: the band where a head's sand stops short of the true sand "
                         "(the U-Net paper's border weighting, per class); repeatable")
    ap.add_argument("--edge-radius", type=int, default=4,
                    help="half-width in pixels, at the training size, of --edge-boost's band (default 4)")
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--out-onnx", required=True)
    ap.add_argument("--out-pt", default=None, help="state_dict checkpoint, written after every epoch")
    ap.add_argument("--log-json", default=None, help="recipe, per-epoch loss and validation metrics, final metrics")
    ap.add_argument("--size", type=int, default=256,
                    help="training resolution (square): frames of another size are resized to it (datasets.load)")
    ap.add_argument("--init-onnx", default=None,
                    help="fine-tune: start from this exported ONNX file (same width and heads; see init_from_onnx.py) "
                         "instead of random weights")
    ap.add_argument("--stop-after-s", type=float, default=None,
                    help="wall-clock safety: stop after the epoch that passes this many seconds (the schedule still "
                         "assumes --epochs; the epochs done are reported)")
    a = ap.parse_args()
    r = dict(RECIPES[a.recipe])
    for k in r:
        v = getattr(a, k)
        if v is not None:
            r[k] = v

    torch.set_num_threads(a.threads)
    torch.manual_seed(a.seed)
    torch.use_deterministic_algorithms(True, warn_only=True)
    rng = np.random.default_rng(a.seed)

    heads = TASK_HEADS[a.task]
    tasks = [t for t, _ in heads]
    t0 = time.time()
    tr_rgb, tr_lab = datasets.load(a.data, "train", size=a.size)
    va_rgb, va_lab = datasets.load(a.data, "val", size=a.size)
    te_rgb, te_lab = datasets.load(a.data, "test", size=a.size)
    print(f"loaded train {len(tr_rgb)} / val {len(va_rgb)} / test {len(te_rgb)} frames from {a.data} "
          f"in {time.time() - t0:.1f} s", flush=True)
    power = {"inverse": 1.0, "sqrt": 0.5, "none": 0.0}[r["class_weights"]]
    try:
        boosted = datasets.boost_weights({t: datasets.class_weights(tr_lab[t], power=power) for t in tasks},
                                         a.boost, CLASS_NAMES)
        edges = [datasets.parse_class_factor(e, "--edge-boost", tasks, CLASS_NAMES) for e in a.edge_boost]
    except ValueError as e:
        ap.error(str(e))
    if a.edge_radius < 1:
        ap.error("--edge-radius must be at least 1")
    weights = {t: torch.tensor(boosted[t], dtype=torch.float32) for t in tasks}
    for t in tasks:
        print(f"{t} class weights ({r['class_weights']}, train split): {[round(float(v), 5) for v in weights[t]]}",
              flush=True)
    crit = {t: nn.CrossEntropyLoss(weight=weights[t], ignore_index=datasets.IGNORE) for t in tasks}
    edge_of = {t: [(c, f) for tt, c, f in edges if tt == t] for t in tasks}

    net = UNet(a.features, heads=heads)
    init = None
    if a.init_onnx:
        layers = init_from_onnx.load(net, a.init_onnx, to_input(tr_rgb[:64]))
        probe = va_rgb[:2] if len(va_rgb) else tr_rgb[:2]
        diff = max(ort_vs_torch(net, a.init_onnx, to_input(probe[i:i + 1]))[0] for i in range(len(probe)))
        init = {"onnx": a.init_onnx, "layers": layers, "ort_vs_loaded_max_abs_diff": diff,
                "val_at_start": {t: {kk: v[kk] for kk in ("pixel_accuracy", "miou", "iou")}
                                 for t, v in evaluate(net, va_rgb, va_lab, tasks).items()} if len(va_rgb) else {}}
        print(f"initialised {layers} layers from {a.init_onnx}: onnxruntime vs loaded net max abs diff {diff:.3e}; "
              f"val at start {init['val_at_start'] and fmt(init['val_at_start'])}", flush=True)
    n = len(tr_rgb)
    steps_per_epoch = math.ceil(n / r["batch"])
    steps = math.ceil(r["epochs"] * steps_per_epoch)
    params = sum(p.numel() for p in net.parameters())
    mac = macs(net)
    print(f"UNet-{a.features} {a.task}: {params} parameters, {mac / 1e6:.1f} M MACs at 256x256; recipe {a.recipe} {r}; "
          f"{steps} steps ({steps_per_epoch} per epoch)", flush=True)
    if r["optimizer"] == "adam":
        opt = torch.optim.Adam(net.parameters(), lr=r["lr"], weight_decay=r["weight_decay"])
    else:
        opt = torch.optim.AdamW(net.parameters(), lr=r["lr"], weight_decay=r["weight_decay"])
    sched = torch.optim.lr_scheduler.LambdaLR(opt, lr_lambda(r["schedule"], steps, steps_per_epoch))

    log = {"task": a.task, "heads": [list(h) for h in heads], "features": a.features, "parameters": params,
           "macs_256": mac, "recipe": a.recipe, "settings": r, "seed": a.seed, "threads": a.threads,
           "data": a.data, "size": a.size, "frames": {"train": n, "val": len(va_rgb), "test": len(te_rgb)},
           "class_weights": {t: [float(v) for v in weights[t]] for t in tasks}, "boost": a.boost,
           "edge_boost": a.edge_boost, "edge_radius": a.edge_radius if a.edge_boost else None,
           "torch": torch.__version__, "init": init, "epochs": []}
    t_train = time.time()
    step = 0
    epoch = 0
    while step < steps:
        net.train()
        order = rng.permutation(n)
        run_loss, k = 0.0, 0
        for s in range(0, n, r["batch"]):
            if step >= steps:
                break
            idx = np.sort(order[s:s + r["batch"]])
            x = to_input(tr_rgb[idx])
            y = {t: torch.from_numpy(tr_lab[t][idx].astype(np.int64)) for t in tasks}
            x, y = augment(x, y, rng, r["augment"])
            out = net.split(net(x))
            loss = sum(edge_weighted_loss(out[t], y[t], weights[t], edge_of[t], a.edge_radius) if edge_of[t]
                       else crit[t](out[t], y[t]) for t in tasks)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            sched.step()
            run_loss += loss.item()
            k += 1
            step += 1
        epoch += 1
        el = time.time() - t_train
        val = evaluate(net, va_rgb, va_lab, tasks) if len(va_rgb) else {}
        rec = {"epoch": epoch, "steps": step, "train_loss": run_loss / max(k, 1), "lr": sched.get_last_lr()[0],
               "wall_s": round(el, 1), "val": {t: {kk: v[kk] for kk in ("pixel_accuracy", "miou", "iou")}
                                               for t, v in val.items()}}
        log["epochs"].append(rec)
        print(f"epoch {epoch} step {step}/{steps} loss {rec['train_loss']:.4f} lr {rec['lr']:.2e} {el:.0f} s "
              f"val {fmt(val)}", flush=True)
        if a.out_pt:
            torch.save({"state_dict": net.state_dict(), "step": step, "heads": heads}, a.out_pt)
        if a.log_json:
            json.dump(log, open(a.log_json, "w"), indent=1)
        if a.stop_after_s is not None and el > a.stop_after_s and step < steps:
            print(f"wall-clock limit reached: stopping after epoch {epoch} ({step} of {steps} steps)", flush=True)
            break
    log["train_wall_s"] = round(time.time() - t_train, 1)
    log["steps_done"] = step
    log["steps_scheduled"] = steps

    log["test"] = evaluate(net, te_rgb, te_lab, tasks)
    if len(va_rgb):
        log["val"] = evaluate(net, va_rgb, va_lab, tasks)
    log["train_first32"] = evaluate(net, tr_rgb[:32], {t: tr_lab[t][:32] for t in tasks}, tasks)
    for split in ("test", "val", "train_first32"):
        if split in log:
            print(f"{split}: {fmt(log[split])}", flush=True)
            for t, v in log[split].items():
                print(f"  {t} IoU " + " ".join(f"{c}={'-' if x is None else f'{x:.3f}'}" for c, x in v["iou"].items()),
                      flush=True)

    os.makedirs(os.path.dirname(os.path.abspath(a.out_onnx)), exist_ok=True)
    hist = export_onnx(net, a.out_onnx)
    diff, _, _ = ort_vs_torch(net, a.out_onnx, to_input(te_rgb[:1] if len(te_rgb) else tr_rgb[:1]))
    log["onnx"] = {"path": a.out_onnx, "bytes": os.path.getsize(a.out_onnx), "op_histogram": hist,
                   "ort_vs_torch_max_abs_diff_256": diff}
    print(f"exported {a.out_onnx} ({log['onnx']['bytes']} bytes); ops {hist}; onnxruntime vs PyTorch max abs diff "
          f"{diff:.3e}", flush=True)
    if a.log_json:
        json.dump(log, open(a.log_json, "w"), indent=1)


if __name__ == "__main__":
    main()
