"""Regenerates unet2_bn.onnx: the seed-topology UNet with 2 initial features, seeded random
weights and BatchNorm statistics, exported WITHOUT constant folding so that every
BatchNormalization node stays in the graph (the quantizer's BatchNorm folding is tested
against tract, which runs them unfolded).

  python3 model-quant/tests/data/make_unet2_bn.py model-quant/tests/data/unet2_bn.onnx
"""
import collections
import os
import sys

import onnx
import torch
import torch.nn as nn

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "..", "training"))
from unet import UNet, WithSoftmax  # noqa: E402

torch.manual_seed(3)
net = UNet(features=2)
for m in net.modules():
    if isinstance(m, nn.BatchNorm2d):
        m.running_mean.uniform_(-0.2, 0.2)
        m.running_var.uniform_(0.5, 2.0)
        m.weight.data.uniform_(0.5, 1.5)
        m.bias.data.normal_(0, 0.1)
net.eval()
torch.onnx.export(
    WithSoftmax(net), torch.rand(1, 3, 32, 32), sys.argv[1], dynamo=False, opset_version=13,
    do_constant_folding=False, training=torch.onnx.TrainingMode.PRESERVE,
    input_names=["rgb"], output_names=["prob"],
    dynamic_axes={"rgb": {2: "h", 3: "w"}, "prob": {2: "h", 3: "w"}},
)
print(collections.Counter(n.op_type for n in onnx.load(sys.argv[1]).graph.node))
