"""The seed UNet topology (paper / seed-facts): classic 5-level UNet.

Levels carry f, 2f, 4f, 8f, 16f features; 4 max-pools 2x2 on the way down;
each level is two [Conv2d 3x3 pad 1 + BatchNorm2d + ReLU]; up-sampling is a
ConvTranspose2d kernel 2 stride 2 (16f -> 8f etc.); the skip tensor is
concatenated FIRST, then the up-sampled tensor (torch.cat([skip, up], 1));
a 1x1 Conv head gives the class logits of every head, concatenated in channel
order (`heads`, e.g. (("semantic", 4), ("roughness", 4)) for the multitask net: one
shared encoder and decoder, two 1x1 heads, stored as one 1x1 Conv with 8 outputs,
which is the same function). Input: RGB float NCHW scaled by 1/255 (no mean/std).
Height and width must be multiples of 16.

Export contract (read by regolith-quant): ONNX metadata `regolith.heads` =
"task:classes[,task:classes]"; one head: Softmax appended, output `prob`; several heads:
output `logits` with no Softmax (softmax is per head, which the core's head computes).
"""
import torch
import torch.nn as nn


class DoubleConv(nn.Sequential):
    def __init__(self, cin, cout):
        super().__init__(
            nn.Conv2d(cin, cout, 3, padding=1, bias=True),
            nn.BatchNorm2d(cout),
            nn.ReLU(inplace=True),
            nn.Conv2d(cout, cout, 3, padding=1, bias=True),
            nn.BatchNorm2d(cout),
            nn.ReLU(inplace=True),
        )


class UNet(nn.Module):
    def __init__(self, features=8, in_ch=3, classes=4, heads=None):
        super().__init__()
        self.heads = tuple(heads) if heads else (("semantic", classes),)
        classes = sum(c for _, c in self.heads)
        f = features
        ch = [f, 2 * f, 4 * f, 8 * f, 16 * f]
        self.down = nn.ModuleList()
        c = in_ch
        for co in ch:
            self.down.append(DoubleConv(c, co))
            c = co
        self.pool = nn.MaxPool2d(2, 2)
        self.up = nn.ModuleList()
        self.dec = nn.ModuleList()
        for co in reversed(ch[:-1]):
            self.up.append(nn.ConvTranspose2d(2 * co, co, 2, stride=2))
            self.dec.append(DoubleConv(2 * co, co))
        self.head = nn.Conv2d(f, classes, 1)

    def forward(self, x):
        skips = []
        for i, block in enumerate(self.down):
            x = block(x)
            if i < len(self.down) - 1:
                skips.append(x)
                x = self.pool(x)
        for up, dec, skip in zip(self.up, self.dec, reversed(skips)):
            x = dec(torch.cat([skip, up(x)], dim=1))
        return self.head(x)

    def split(self, logits):
        """{task: logits of that head} of the concatenated head output."""
        out, c0 = {}, 0
        for task, c in self.heads:
            out[task] = logits[:, c0:c0 + c]
            c0 += c
        return out


def heads_key(heads):
    return ",".join(f"{t}:{c}" for t, c in heads)


def macs(net, size=256):
    """Multiply-accumulates of one forward pass at size x size (Conv and ConvTranspose)."""
    total = 0
    hooks = []

    def conv_hook(m, inp, out):
        nonlocal total
        k = m.kernel_size[0] * m.kernel_size[1]
        if isinstance(m, nn.ConvTranspose2d):
            total += inp[0].shape[2] * inp[0].shape[3] * m.in_channels * m.out_channels * k
        else:
            total += out.shape[2] * out.shape[3] * m.in_channels * m.out_channels * k // m.groups

    for m in net.modules():
        if isinstance(m, (nn.Conv2d, nn.ConvTranspose2d)):
            hooks.append(m.register_forward_hook(conv_hook))
    was = net.training
    net.eval()
    with torch.no_grad():
        net(torch.zeros(1, 3, size, size))
    net.train(was)
    for h in hooks:
        h.remove()
    return total


class WithSoftmax(nn.Module):
    """Export wrapper: logits -> per-pixel class probabilities (Softmax over channels)."""

    def __init__(self, net):
        super().__init__()
        self.net = net

    def forward(self, rgb):
        return torch.softmax(self.net(rgb), dim=1)


ALLOWED_OPS = {"Conv", "BatchNormalization", "Relu", "MaxPool", "ConvTranspose", "Concat", "Softmax"}


def output_name(net):
    return "prob" if len(getattr(net, "heads", ((None, 4),))) == 1 else "logits"


def export_onnx(net, path, size=256, opset=17):
    """Export `net` (eval mode; Softmax appended for a single head) with the fixed settings
    the Rust quantizer expects, and the `regolith.heads` metadata; returns the ONNX op
    histogram. Raises if a disallowed op appears or the weights are not stored inline."""
    import collections
    import onnx

    net.eval()
    out = output_name(net)
    model = (WithSoftmax(net) if out == "prob" else net).eval()
    dummy = torch.zeros(1, 3, size, size)
    with torch.no_grad():
        torch.onnx.export(
            model, (dummy,), path,
            dynamo=False, opset_version=opset, do_constant_folding=True,
            input_names=["rgb"], output_names=[out],
            dynamic_axes={"rgb": {2: "h", 3: "w"}, out: {2: "h", 3: "w"}},
        )
    m = onnx.load(path)
    if hasattr(net, "heads"):
        e = m.metadata_props.add()
        e.key, e.value = "regolith.heads", heads_key(net.heads)
        onnx.save(m, path)
    onnx.checker.check_model(m)
    for t in m.graph.initializer:
        if t.data_location == onnx.TensorProto.EXTERNAL:
            raise RuntimeError(f"initializer {t.name} stored externally")
    hist = collections.Counter(n.op_type for n in m.graph.node)
    bad = set(hist) - ALLOWED_OPS
    if bad:
        raise RuntimeError(f"disallowed ONNX ops in export: {sorted(bad)} (histogram {dict(hist)})")
    return dict(sorted(hist.items()))


def ort_vs_torch(net, path, x):
    """Max abs difference between onnxruntime and PyTorch outputs for input x (1,3,H,W)."""
    import onnxruntime as ort

    so = ort.SessionOptions()
    so.intra_op_num_threads = 2
    so.inter_op_num_threads = 1
    sess = ort.InferenceSession(path, so, providers=["CPUExecutionProvider"])
    name = output_name(net)
    out = sess.run([name], {"rgb": x.numpy()})[0]
    with torch.no_grad():
        ref = (WithSoftmax(net.eval()) if name == "prob" else net.eval())(x).numpy()
    return float(abs(out - ref).max()), out, ref
