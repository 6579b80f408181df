"""Train the seed-topology UNet on the Regolith simulator dataset and export it to ONNX.

Example (the committed verify/data/unet8_semantic.onnx):
  python3 training/train_unet.py --data /tmp/regolith_ds --task semantic --features 8 \
      --steps 2000 --batch 16 --crop 128 --lr 3e-3 --seed 7 \
      --out-onnx verify/data/unet8_semantic.onnx --metrics-json /tmp/unet8_metrics.json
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
import torch.nn.functional as F

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from pngio import read_png  # noqa: E402
from unet import UNet, export_onnx, ort_vs_torch  # noqa: E402

CLASS_NAMES = {
    "semantic": ["soil", "bedrock", "sand", "big_rock"],
    "roughness": ["LV0", "LV1", "LV2", "LV3"],
}


def load_split(data, task, ids):
    rgb = np.stack([read_png(os.path.join(data, "rgb", f"{i:04d}.png"))[..., :3] for i in ids])
    lab = np.stack([read_png(os.path.join(data, task, f"{i:04d}.png")) for i in ids])
    return torch.from_numpy(rgb).permute(0, 3, 1, 2).contiguous(), torch.from_numpy(lab.astype(np.int64))


def to_input(rgb_u8):
    return rgb_u8.float() / 255.0


@torch.no_grad()
def evaluate(net, rgb, lab, classes=4, batch=4):
    net.eval()
    conf = torch.zeros(classes, classes, dtype=torch.int64)
    top1 = []
    margins = []
    for s in range(0, rgb.shape[0], batch):
        x = to_input(rgb[s:s + batch])
        y = lab[s:s + batch]
        p = torch.softmax(net(x), dim=1)
        pred = p.argmax(1)
        m = y != 255
        conf += torch.bincount(y[m] * classes + pred[m], minlength=classes * classes).reshape(classes, classes)
        t2 = p.topk(2, dim=1).values
        top1.append(t2[:, 0].reshape(-1))
        margins.append((t2[:, 0] - t2[:, 1]).reshape(-1))
    top1 = torch.cat(top1)
    margins = torch.cat(margins)
    tp = conf.diag().double()
    iou = tp / (conf.sum(0) + conf.sum(1) - conf.diag()).double().clamp(min=1)
    present = conf.sum(1) > 0
    return {
        "pixel_accuracy": float(tp.sum() / conf.sum()),
        "iou": [float(v) if present[c] else None for c, v in enumerate(iou)],
        "mean_iou_present": float(iou[present].mean()),
        "confusion_rows_true_cols_pred": conf.tolist(),
        "mean_top1_prob": float(top1.mean()),
        "share_margin_lt_0.05": float((margins < 0.05).double().mean()),
        "share_margin_lt_0.01": float((margins < 0.01).double().mean()),
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", required=True, help="dataset dir written by `regolith dataset`")
    ap.add_argument("--task", choices=["semantic", "roughness"], default="semantic")
    ap.add_argument("--features", type=int, default=8)
    ap.add_argument("--steps", type=int, default=2000, help="optimizer steps (ignored if --epochs given)")
    ap.add_argument("--epochs", type=int, default=None, help="passes over the train split (overrides --steps)")
    ap.add_argument("--batch", type=int, default=16)
    ap.add_argument("--crop", type=int, default=128, help="random square crop for training (multiple of 16; 256 = full frame)")
    ap.add_argument("--lr", type=float, default=3e-3, help="Adam peak learning rate (cosine decay, 50-step warm-up)")
    ap.add_argument("--weight-decay", type=float, default=1e-4)
    ap.add_argument("--class-weights", choices=["stats", "sqrt", "none"], default="stats",
                    help="stats: the Weighted Cross Entropy weights of stats.json; sqrt: their square roots (renormalised); none: plain CE")
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--out-onnx", required=True)
    ap.add_argument("--init", default=None, help="start from this --out-pt checkpoint (continued training)")
    ap.add_argument("--out-pt", default=None, help="optional state_dict checkpoint")
    ap.add_argument("--metrics-json", default=None)
    ap.add_argument("--log-every", type=int, default=100)
    ap.add_argument("--stop-after-s", type=float, default=None,
                    help="wall-clock safety: stop training early after this many seconds (the LR schedule still assumes --steps; "
                         "the steps actually done are reported; reproduce such a run with --stop-step)")
    ap.add_argument("--stop-step", type=int, default=None, help="stop after this many steps (schedule still assumes --steps)")
    a = ap.parse_args()

    torch.set_num_threads(a.threads)
    torch.manual_seed(a.seed)
    np.random.seed(a.seed)
    torch.use_deterministic_algorithms(True, warn_only=True)
    rng = np.random.default_rng(a.seed)

    splits = json.load(open(os.path.join(a.data, "splits.json")))
    stats = json.load(open(os.path.join(a.data, "stats.json")))
    w = torch.tensor(stats[a.task]["weights_list"], dtype=torch.float32)
    if a.class_weights == "sqrt":
        w = w.sqrt()
        w = w / w[w > 0].mean()
    elif a.class_weights == "none":
        w = torch.ones(4)
    print(f"class weights ({a.class_weights}): {[round(float(v), 5) for v in w]}", flush=True)

    t0 = time.time()
    tr_rgb, tr_lab = load_split(a.data, a.task, splits["train"])
    te_rgb, te_lab = load_split(a.data, a.task, splits["test"])
    va_rgb, va_lab = load_split(a.data, a.task, splits["val"]) if splits["val"] else (None, None)
    print(f"loaded train {len(splits['train'])} / val {len(splits['val'])} / test {len(splits['test'])} frames "
          f"in {time.time() - t0:.1f} s", flush=True)

    n = tr_rgb.shape[0]
    H, W = tr_rgb.shape[2:]
    steps = a.steps if a.epochs is None else math.ceil(a.epochs * n * (H * W) / (a.batch * a.crop * a.crop))
    net = UNet(a.features)
    print(f"UNet-{a.features}: {sum(p.numel() for p in net.parameters())} parameters; {steps} steps of batch {a.batch} "
          f"crop {a.crop}", flush=True)
    if a.init:
        ck = torch.load(a.init)
        net.load_state_dict(ck["state_dict"])
        print(f"initialised from {a.init} (step {ck.get('step')})", flush=True)
    opt = torch.optim.AdamW(net.parameters(), lr=a.lr, weight_decay=a.weight_decay)
    warm = min(50, steps // 10 + 1)
    sched = torch.optim.lr_scheduler.LambdaLR(
        opt, lambda s: (s + 1) / warm if s < warm else 0.5 * (1 + math.cos(math.pi * (s - warm) / max(1, steps - warm))))
    crit = nn.CrossEntropyLoss(weight=w, ignore_index=255)

    t_train = time.time()
    run_loss = 0.0
    steps_done = 0
    for step in range(steps):
        if a.stop_step is not None and step >= a.stop_step:
            break
        if a.stop_after_s is not None and time.time() - t_train > a.stop_after_s:
            print(f"wall-clock limit reached: stopping after {step} of {steps} steps", flush=True)
            break
        net.train()
        idx = rng.integers(0, n, a.batch)
        ys = rng.integers(0, H - a.crop + 1, a.batch)
        xs = rng.integers(0, W - a.crop + 1, a.batch)
        flip = rng.random(a.batch) < 0.5
        xb, yb = [], []
        for i, y0, x0, fl in zip(idx, ys, xs, flip):
            r = tr_rgb[i, :, y0:y0 + a.crop, x0:x0 + a.crop]
            l = tr_lab[i, y0:y0 + a.crop, x0:x0 + a.crop]
            if fl:
                r, l = r.flip(-1), l.flip(-1)
            xb.append(r)
            yb.append(l)
        x = to_input(torch.stack(xb))
        y = torch.stack(yb)
        loss = crit(net(x), y)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        sched.step()
        run_loss += loss.item()
        steps_done = step + 1
        if (step + 1) % a.log_every == 0 or step + 1 == steps:
            k = (step % a.log_every) + 1
            el = time.time() - t_train
            print(f"step {step + 1}/{steps} loss {run_loss / k:.4f} lr {sched.get_last_lr()[0]:.2e} "
                  f"{el:.0f} s ({el / (step + 1):.3f} s/step)", flush=True)
            run_loss = 0.0
            if a.out_pt:
                torch.save({"state_dict": net.state_dict(), "step": step + 1}, a.out_pt)
    train_s = time.time() - t_train

    net.eval()
    metrics = {"task": a.task, "features": a.features, "steps_scheduled": steps, "steps_done": steps_done, "batch": a.batch, "crop": a.crop,
               "lr": a.lr, "seed": a.seed, "init": a.init, "class_weights_mode": a.class_weights,
               "class_weights": [float(v) for v in w], "train_wall_s": round(train_s, 1),
               "threads": a.threads, "class_names": CLASS_NAMES[a.task]}
    metrics["test"] = evaluate(net, te_rgb, te_lab)
    if va_rgb is not None:
        metrics["val"] = evaluate(net, va_rgb, va_lab)
    metrics["train_first32"] = evaluate(net, tr_rgb[:32], tr_lab[:32])
    for k in ("test", "val", "train_first32"):
        if k in metrics:
            m = metrics[k]
            print(f"{k}: pixel acc {m['pixel_accuracy']:.4f}  IoU "
                  + " ".join(f"{nm}={'-' if v is None else f'{v:.3f}'}" for nm, v in zip(CLASS_NAMES[a.task], m["iou"]))
                  + f"  mean top1 prob {m['mean_top1_prob']:.4f}  margin<0.05 {m['share_margin_lt_0.05']:.4f}", flush=True)

    if a.out_pt:
        torch.save({"state_dict": net.state_dict(), "step": steps_done}, a.out_pt)
    os.makedirs(os.path.dirname(os.path.abspath(a.out_onnx)), exist_ok=True)
    hist = export_onnx(net, a.out_onnx)
    diff, _, _ = ort_vs_torch(net, a.out_onnx, to_input(te_rgb[:1]))
    metrics["onnx_op_histogram"] = hist
    metrics["ort_vs_torch_max_abs_diff_256"] = diff
    metrics["onnx_bytes"] = os.path.getsize(a.out_onnx)
    print(f"exported {a.out_onnx} ({metrics['onnx_bytes']} bytes); ops {hist}; onnxruntime vs PyTorch max abs diff "
          f"(test frame {splits['test'][0]}, 256x256): {diff:.3e}", flush=True)
    if a.metrics_json:
        json.dump(metrics, open(a.metrics_json, "w"), indent=1)


if __name__ == "__main__":
    main()
