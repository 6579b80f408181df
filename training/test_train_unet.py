"""Tests of train_unet.edge_weighted_loss (needs torch; skipped without it)."""
import os
import sys
import unittest

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
try:
    import torch
    import train_unet
except ImportError:  # CI installs no torch: no step trains
    torch = None


@unittest.skipIf(torch is None, "torch not installed")
class EdgeWeightedLoss(unittest.TestCase):
    def setUp(self):
        g = torch.Generator().manual_seed(3)
        self.logits = torch.randn(2, 4, 6, 6, generator=g)
        y = np.zeros((2, 6, 6), np.int64)
        y[:, :, 3:] = 2  # sand on the right half: an edge between columns 2 and 3
        y[1, 0, 0] = 255  # one ignored pixel
        self.y = torch.from_numpy(y)
        self.w = torch.tensor([0.1, 0.2, 0.5, 0.2])

    def test_without_bands_it_is_the_weighted_cross_entropy(self):
        ref = torch.nn.CrossEntropyLoss(weight=self.w, ignore_index=255)(self.logits, self.y)
        for edges in ([], [(2, 1.0)]):
            got = train_unet.edge_weighted_loss(self.logits, self.y, self.w, edges, 1)
            self.assertAlmostEqual(float(got), float(ref), places=6)

    def test_band_pixels_weigh_factor_times_more(self):
        got = float(train_unet.edge_weighted_loss(self.logits, self.y, self.w, [(2, 3.0)], 1))
        # By hand: columns 2 and 3 are the radius-1 band; the ignored pixel counts nowhere.
        logp = torch.log_softmax(self.logits, 1).numpy()
        y = self.y.numpy()
        num = den = 0.0
        for n in range(2):
            for i in range(6):
                for j in range(6):
                    c = y[n, i, j]
                    if c == 255:
                        continue
                    wt = float(self.w[c]) * (3.0 if j in (2, 3) else 1.0)
                    num += -wt * logp[n, c, i, j]
                    den += wt
        self.assertAlmostEqual(got, num / den, places=5)


if __name__ == "__main__":
    unittest.main()
