"""init_from_onnx: an exported net loaded into a fresh one computes the exported function.
Needs torch, onnx and onnxruntime (training/requirements.txt); skipped without them (CI
installs no torch: no CI step trains)."""
import importlib.util
import os
import sys
import tempfile
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
HAVE = all(importlib.util.find_spec(m) for m in ("torch", "onnx", "onnxruntime"))


@unittest.skipUnless(HAVE, "needs torch, onnx and onnxruntime")
class InitFromOnnx(unittest.TestCase):
    def test_loaded_net_matches_export_and_differs_from_fresh(self):
        import torch
        import init_from_onnx
        from unet import UNet, export_onnx, ort_vs_torch

        def max_abs_diff(net, path, x):
            return max(ort_vs_torch(net, path, x[i:i + 1])[0] for i in range(x.shape[0]))

        torch.manual_seed(3)
        heads = (("semantic", 4), ("roughness", 4))
        src = UNet(4, heads=heads)
        # Non-trivial BatchNorm statistics and affine terms, so the fold is not an identity.
        with torch.no_grad():
            for m in src.modules():
                if isinstance(m, torch.nn.BatchNorm2d):
                    m.running_mean.uniform_(-0.5, 0.5)
                    m.running_var.uniform_(0.5, 2.0)
                    m.weight.uniform_(0.5, 1.5)
                    m.bias.uniform_(-0.2, 0.2)
        x = torch.rand(3, 3, 32, 32)
        with tempfile.TemporaryDirectory() as d:
            path = os.path.join(d, "net.onnx")
            export_onnx(src, path, size=32)
            dst = UNet(4, heads=heads)
            fresh = max_abs_diff(dst, path, x)
            layers = init_from_onnx.load(dst, path, torch.rand(8, 3, 32, 32))
            diff = max_abs_diff(dst, path, x)
        self.assertEqual(layers, 23)
        self.assertLess(diff, 1e-4)
        self.assertGreater(fresh, 1e-2)
        src.eval()
        with torch.no_grad():
            self.assertLess(float((src(x) - dst(x)).abs().max()), 1e-4)

    def test_width_mismatch_is_refused(self):
        import torch
        import init_from_onnx
        from unet import UNet, export_onnx

        heads = (("semantic", 4), ("roughness", 4))
        with tempfile.TemporaryDirectory() as d:
            path = os.path.join(d, "net.onnx")
            export_onnx(UNet(4, heads=heads), path, size=32)
            with self.assertRaises(ValueError):
                init_from_onnx.load(UNet(8, heads=heads), path, torch.rand(2, 3, 32, 32))


if __name__ == "__main__":
    unittest.main()
