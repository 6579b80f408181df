"""Start a UNet from an exported ONNX file, for fine-tuning (`train_unet.py --init-onnx`).

The export folds every BatchNorm into the Conv before it, so the file holds W' = W g / s and
b' = (b - m) g / s + beta, and no BatchNorm. Loading puts W', b' into the Conv and then makes
each BatchNorm reproduce its input: its running mean and variance are set to the statistics
of the Conv's output over calibration frames, and its scale and shift to sqrt(var + eps) and
that mean. In eval mode the net then computes exactly the ONNX function; in train mode the
batch statistics are close to the calibration ones, so fine-tuning starts near the exported
net instead of at a random BatchNorm.
"""
import torch
import torch.nn as nn


def _module_path(node_name):
    # node name "/down.0/down.0.0/Conv" -> "down.0.0"; "/head/Conv" -> "head"
    parts = node_name.strip("/").split("/")
    if len(parts) < 2:
        raise ValueError(f"cannot tell the module of ONNX node {node_name!r}")
    return parts[-2]


@torch.no_grad()
def load(net, onnx_path, calib_x):
    """Loads `onnx_path` into `net` (a `unet.UNet` of the same width and heads); `calib_x`
    is a (N, 3, H, W) float batch for the BatchNorm statistics. Returns the number of
    layers loaded. Raises on any shape or name mismatch."""
    import onnx
    from onnx import numpy_helper

    m = onnx.load(onnx_path)
    inits = {t.name: numpy_helper.to_array(t) for t in m.graph.initializer}
    modules = dict(net.named_modules())
    loaded = set()
    for node in m.graph.node:
        if node.op_type not in ("Conv", "ConvTranspose"):
            continue
        path = _module_path(node.name)
        mod = modules.get(path)
        want = nn.Conv2d if node.op_type == "Conv" else nn.ConvTranspose2d
        if not isinstance(mod, want):
            raise ValueError(f"ONNX {node.op_type} {node.output[0]} has no {want.__name__} '{path}' in the net")
        w = torch.from_numpy(inits[node.input[1]].copy())
        b = torch.from_numpy(inits[node.input[2]].copy())
        if w.shape != mod.weight.shape or b.shape != mod.bias.shape:
            raise ValueError(f"{path}: ONNX {tuple(w.shape)} / {tuple(b.shape)} against "
                             f"{tuple(mod.weight.shape)} / {tuple(mod.bias.shape)}")
        mod.weight.copy_(w)
        mod.bias.copy_(b)
        loaded.add(path)
    convs = {n for n, x in modules.items() if isinstance(x, (nn.Conv2d, nn.ConvTranspose2d))}
    if loaded != convs:
        raise ValueError(f"layers not in the ONNX file: {sorted(convs - loaded)}")

    # BatchNorm after the Conv at 'a.b.k' is 'a.b.(k+1)' (DoubleConv's order).
    bns = {}
    for name, mod in modules.items():
        if isinstance(mod, nn.BatchNorm2d):
            head, _, k = name.rpartition(".")
            bns[f"{head}.{int(k) - 1}"] = mod
            # Identity first, so the statistics pass computes the ONNX function.
            mod.running_mean.zero_()
            mod.running_var.fill_(1.0 - mod.eps)
            mod.weight.fill_(1.0)
            mod.bias.zero_()
    sums = {p: [0.0, 0.0, 0] for p in bns}
    hooks = []
    for p in bns:
        def hook(_m, _i, out, p=p):
            y = out.double()
            sums[p][0] = sums[p][0] + y.sum((0, 2, 3))
            sums[p][1] = sums[p][1] + (y * y).sum((0, 2, 3))
            sums[p][2] += y.shape[0] * y.shape[2] * y.shape[3]
        hooks.append(modules[p].register_forward_hook(hook))
    was_training = net.training
    net.eval()
    try:
        for s in range(0, calib_x.shape[0], 8):
            net(calib_x[s:s + 8])
    finally:
        for h in hooks:
            h.remove()
    for p, bn in bns.items():
        s1, s2, n = sums[p]
        mean = s1 / n
        var = (s2 / n - mean * mean).clamp(min=0.0)
        bn.running_mean.copy_(mean.float())
        bn.running_var.copy_(var.float())
        bn.weight.copy_(torch.sqrt(var + bn.eps).float())
        bn.bias.copy_(mean.float())
    net.train(was_training)
    return len(loaded)

