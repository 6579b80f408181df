"""Export the seed-topology UNet with seeded random (untrained) weights to ONNX, with the same
export settings as train_unet.py (opset 13, input "rgb", output "prob" = softmax, dynamic H/W,
batch 1, weights inline). Used for benchmarks (e.g. UNet-16), whose output is not committed, and
for the quantizer's multitask test model (the second command below, committed).

--heads TASK:N[,TASK:N] (tasks semantic, roughness) writes the ONNX metadata_props key
regolith.heads that regolith-quant reads. One entry: the network has N classes and the usual
softmax output "prob". Several: a multitask network whose output "logits" (1, sum N, H, W) has no
Softmax, the heads' logits in the order given (e.g. semantic:4,roughness:4: channels 0-3 semantic,
4-7 roughness).

BatchNorm gets non-trivial eval-mode statistics: gamma ~ U(0.5, 1.5), beta ~ N(0, 0.1), and the
running mean/var are measured by a few train-mode forward passes on seeded random images (so the
activations stay well scaled through the network), then the net is put in eval mode.

  python3 training/export_random.py --features 16 --out /tmp/unet16_random.onnx
  python3 training/export_random.py --features 2 --seed 3 --heads semantic:4,roughness:4 \
      --out model-quant/tests/data/unet2_multitask.onnx
"""
import argparse
import os
import sys

import torch
import torch.nn as nn

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from unet import ALLOWED_OPS, UNet, export_onnx, ort_vs_torch  # noqa: E402

TASKS = ("semantic", "roughness")
HEADS_KEY = "regolith.heads"


def parse_heads(s):
    """[(task, channels)] from "task:n[,task:n]"; raises naming a bad entry."""
    heads = []
    for entry in s.split(","):
        task, sep, n = entry.strip().partition(":")
        if not sep or task not in TASKS or not n.isdigit() or int(n) < 1:
            raise argparse.ArgumentTypeError(f"heads entry {entry!r}: want task:channels, task in {TASKS}")
        if any(t == task for t, _ in heads):
            raise argparse.ArgumentTypeError(f"heads entry {entry!r}: task {task} given twice")
        heads.append((task, int(n)))
    return heads


def export_logits(net, path, size=256):
    """Export `net` without a Softmax (output "logits"), the settings of unet.export_onnx
    otherwise; returns the ONNX op histogram."""
    import collections
    import onnx

    net.eval()
    with torch.no_grad():
        torch.onnx.export(
            net, (torch.zeros(1, 3, size, size),), path,
            dynamo=False, opset_version=13, do_constant_folding=True,
            input_names=["rgb"], output_names=["logits"],
            dynamic_axes={"rgb": {2: "h", 3: "w"}, "logits": {2: "h", 3: "w"}},
        )
    m = onnx.load(path)
    onnx.checker.check_model(m)
    hist = collections.Counter(n.op_type for n in m.graph.node)
    bad = set(hist) - (ALLOWED_OPS - {"Softmax"})
    if bad:
        raise RuntimeError(f"disallowed ONNX ops in export: {sorted(bad)} (histogram {dict(hist)})")
    return dict(sorted(hist.items()))


def ort_vs_torch_logits(net, path, x):
    """Max abs difference between onnxruntime and PyTorch logits for input x (1,3,H,W)."""
    import onnxruntime as ort

    so = ort.SessionOptions()
    so.intra_op_num_threads = 2
    so.inter_op_num_threads = 1
    sess = ort.InferenceSession(path, so, providers=["CPUExecutionProvider"])
    out = sess.run(["logits"], {"rgb": x.numpy()})[0]
    with torch.no_grad():
        ref = net.eval()(x).numpy()
    return float(abs(out - ref).max())


def write_heads_key(path, heads):
    import onnx

    m = onnx.load(path)
    del m.metadata_props[:]
    p = m.metadata_props.add()
    p.key = HEADS_KEY
    p.value = ",".join(f"{t}:{n}" for t, n in heads)
    onnx.checker.check_model(m)
    onnx.save(m, path)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--features", type=int, default=16)
    ap.add_argument("--out", required=True)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--heads", type=parse_heads, default=None,
                    help="task:channels[,task:channels]: write regolith.heads (several: logits output, no Softmax)")
    a = ap.parse_args()
    torch.set_num_threads(a.threads)
    torch.manual_seed(a.seed)
    if a.heads is None:
        net = UNet(a.features)
    else:
        net = UNet(a.features, classes=sum(n for _, n in a.heads))
    g = torch.Generator().manual_seed(a.seed + 1)
    with torch.no_grad():
        for m in net.modules():
            if isinstance(m, nn.BatchNorm2d):
                m.weight.copy_(0.5 + torch.rand(m.weight.shape, generator=g))
                m.bias.copy_(0.1 * torch.randn(m.bias.shape, generator=g))
                m.reset_running_stats()
                m.momentum = None  # cumulative average over the calibration passes
        net.train()
        for _ in range(4):
            # smooth-ish random images in [0, 1]: low-res noise up-sampled, plus fine noise
            base = torch.rand(2, 3, 16, 16, generator=g)
            x = torch.nn.functional.interpolate(base, size=(128, 128), mode="bilinear", align_corners=False)
            x = (x + 0.1 * torch.rand(2, 3, 128, 128, generator=g)).clamp(0, 1)
            net(x)
        for m in net.modules():
            if isinstance(m, nn.BatchNorm2d):
                m.momentum = 0.1
    net.eval()
    os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
    multitask = a.heads is not None and len(a.heads) > 1
    hist = export_logits(net, a.out) if multitask else export_onnx(net, a.out)
    if a.heads is not None:
        write_heads_key(a.out, a.heads)
    x = torch.rand(1, 3, 256, 256, generator=g)
    if multitask:
        diff = ort_vs_torch_logits(net, a.out, x)
    else:
        diff, _, _ = ort_vs_torch(net, a.out, x)
    print(f"UNet-{a.features} (random, seed {a.seed}): {sum(p.numel() for p in net.parameters())} parameters; "
          f"wrote {a.out} ({os.path.getsize(a.out)} bytes); ops {hist}; onnxruntime vs PyTorch max abs diff "
          f"(256x256): {diff:.3e}")


if __name__ == "__main__":
    main()
