"""Export the seed-topology UNet with seeded random (untrained) weights to ONNX, with the same
export settings as train_unet.py (opset 13, input "rgb", output "prob" = softmax, dynamic H/W,
batch 1, weights inline). Used for benchmarks (e.g. UNet-16); the output is not committed.

BatchNorm gets non-trivial eval-mode statistics: gamma ~ U(0.5, 1.5), beta ~ N(0, 0.1), and the
running mean/var are measured by a few train-mode forward passes on seeded random images (so the
activations stay well scaled through the network), then the net is put in eval mode.

  python3 training/export_random.py --features 16 --out /tmp/unet16_random.onnx
"""
import argparse
import os
import sys

import torch
import torch.nn as nn

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from unet import UNet, export_onnx, ort_vs_torch  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--features", type=int, default=16)
    ap.add_argument("--out", required=True)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=2)
    a = ap.parse_args()
    torch.set_num_threads(a.threads)
    torch.manual_seed(a.seed)
    net = UNet(a.features)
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
    x = torch.rand(1, 3, 256, 256, generator=g)
    diff, _, _ = ort_vs_torch(net, a.out, x)
    print(f"UNet-{a.features} (random, seed {a.seed}): {sum(p.numel() for p in net.parameters())} parameters; "
          f"wrote {a.out} ({os.path.getsize(a.out)} bytes); ops {hist}; onnxruntime vs PyTorch max abs diff "
          f"(256x256): {diff:.3e}")


if __name__ == "__main__":
    main()
