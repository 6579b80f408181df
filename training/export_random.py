"""Export the seed-topology UNet with seeded random (untrained) weights to ONNX, with the same
export as train_unet.py (unet.export_onnx: opset 17, input "rgb", dynamic H/W, batch 1, weights
inline, the regolith.heads metadata). Used for benchmarks (e.g. UNet-16), whose output is not committed, and
for the quantizer's multitask test model (the second command below, committed).

--heads TASK:N[,TASK:N] (tasks semantic, roughness; default semantic:4) sets the heads. One
entry: N classes and the softmax output "prob". Several: a multitask network whose output
"logits" (1, sum N, H, W) has no Softmax, the heads' logits in the order given (e.g.
semantic:4,roughness:4: channels 0-3 semantic, 4-7 roughness).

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
from unet import UNet, export_onnx, ort_vs_torch  # noqa: E402

TASKS = ("semantic", "roughness")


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
    net = UNet(a.features, heads=a.heads)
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
    hist = export_onnx(net, a.out)
    diff, _, _ = ort_vs_torch(net, a.out, torch.rand(1, 3, 256, 256, generator=g))
    print(f"UNet-{a.features} (random, seed {a.seed}): {sum(p.numel() for p in net.parameters())} parameters; "
          f"wrote {a.out} ({os.path.getsize(a.out)} bytes); ops {hist}; onnxruntime vs PyTorch max abs diff "
          f"(256x256): {diff:.3e}")


if __name__ == "__main__":
    main()
