"""Tests of datasets.py (numpy + Pillow only): python3 -m unittest discover -s training -p 'test_*.py'"""
import json
import os
import sys
import tempfile
import unittest
import zlib
import struct

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import datasets  # noqa: E402


def write_png(path, a):
    """Minimal 8-bit grey/RGB PNG writer (filter 0), independent of pngio's reader."""
    a = np.ascontiguousarray(a, np.uint8)
    h, w = a.shape[:2]
    ct = 0 if a.ndim == 2 else 2
    raw = b"".join(b"\x00" + a[y].tobytes() for y in range(h))

    def chunk(t, d):
        return struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(t + d) & 0xFFFFFFFF)

    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, ct, 0, 0, 0))
                + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))


class Ai4MarsLayout(unittest.TestCase):
    def make(self, root):
        rng = np.random.default_rng(3)
        # Two train frames and one test frame, 64x64 grey, working size 32.
        self.img = {n: rng.integers(0, 256, (64, 64), dtype=np.uint8) for n in ("A", "B", "C")}
        self.lab = {n: rng.integers(0, 4, (64, 64), dtype=np.uint8) for n in ("A", "B", "C")}
        self.lab["A"][0:8, :] = 255
        for n in ("A", "B", "C"):
            write_png(os.path.join(root, "images", "edr", n + ".png"), self.img[n])
        write_png(os.path.join(root, "labels", "train", "A.png"), self.lab["A"])
        write_png(os.path.join(root, "labels", "train", "B.png"), self.lab["B"])
        write_png(os.path.join(root, "labels", "test", "masked-gold-min3-100agree", "C_merged.png"), self.lab["C"])
        # A label with no image is skipped.
        write_png(os.path.join(root, "labels", "train", "Z.png"), self.lab["B"])
        mxy = np.zeros((64, 64), np.uint8)
        mxy[48:, :] = 1  # rover deck in the bottom quarter of frame B
        write_png(os.path.join(root, "images", "mxy", "B_mxy.png"), mxy)

    def test_splits_ids_masks_and_resize(self):
        with tempfile.TemporaryDirectory() as root:
            self.make(root)
            self.assertEqual(datasets.layout_of(root), "ai4mars")
            rgb, lab = datasets.load([root], "train", size=32)
            self.assertEqual(rgb.shape, (2, 32, 32, 3))
            # Grey repeated to three channels, 2x2 area mean rounded half up.
            blk = self.img["A"][:2, :2].astype(int)
            self.assertEqual(int(rgb[0, 0, 0, 0]), (blk.sum() + 2) // 4)
            self.assertTrue((rgb[..., 0] == rgb[..., 2]).all())
            # Labels: nearest (the centre sample of each 2x2 block), ids kept, 255 kept.
            self.assertTrue((lab["semantic"][0, 4:] == self.lab["A"][9::2, 1::2]).all())
            self.assertTrue((lab["semantic"][0, :4] == 255).all())
            # Rover mask -> 255 in frame B; the rest untouched.
            self.assertTrue((lab["semantic"][1, 24:] == 255).all())
            self.assertTrue((lab["semantic"][1, :24] == self.lab["B"][1:48:2, 1::2]).all())
            # No roughness in AI4Mars.
            self.assertTrue((lab["roughness"] == 255).all())
            rgb_t, lab_t = datasets.load([root], "test", size=32)
            self.assertEqual(rgb_t.shape[0], 1)
            self.assertTrue((lab_t["semantic"][0] == self.lab["C"][1::2, 1::2]).all())
            self.assertEqual(datasets.load([root], "val", size=32)[0].shape[0], 0)

    def test_two_roots_concatenate(self):
        with tempfile.TemporaryDirectory() as a, tempfile.TemporaryDirectory() as b:
            self.make(a)
            # A Regolith-layout root with one train frame.
            write_png(os.path.join(b, "rgb", "0000.png"), np.full((32, 32, 3), 7, np.uint8))
            write_png(os.path.join(b, "semantic", "0000.png"), np.full((32, 32), 2, np.uint8))
            write_png(os.path.join(b, "roughness", "0000.png"), np.full((32, 32), 1, np.uint8))
            json.dump({"train": [0], "val": [], "test": []}, open(os.path.join(b, "splits.json"), "w"))
            rgb, lab = datasets.load([a, b], "train", size=32)
            self.assertEqual(rgb.shape[0], 3)
            self.assertTrue((rgb[2] == 7).all())
            self.assertTrue((lab["semantic"][2] == 2).all() and (lab["roughness"][2] == 1).all())

    def test_bad_root_is_named(self):
        with tempfile.TemporaryDirectory() as root:
            with self.assertRaises(ValueError) as e:
                datasets.load([root], "train")
            self.assertIn(root, str(e.exception))

    def test_class_weights_inverse_frequency(self):
        lab = np.array([0, 0, 0, 1, 255, 255], np.uint8)
        w = datasets.class_weights(lab)
        # shares 3/4 and 1/4 -> inverse 4/3 and 4, normalised: 0.25, 0.75; absent classes 0.
        np.testing.assert_allclose(w, [0.25, 0.75, 0.0, 0.0])
        # sqrt: 1/sqrt(3/4) and 1/sqrt(1/4) = 2/sqrt(3) and 2 -> 1/(1+sqrt(3)), sqrt(3)/(1+sqrt(3)).
        r3 = np.sqrt(3.0)
        np.testing.assert_allclose(datasets.class_weights(lab, power=0.5), [1 / (1 + r3), r3 / (1 + r3), 0.0, 0.0])

    def test_boost_multiplies_one_class_and_refuses_unknown_names(self):
        names = {"semantic": ["soil", "bedrock", "sand", "big_rock"], "roughness": ["LV0", "LV1", "LV2", "LV3"]}
        w = {"semantic": np.array([0.1, 0.2, 0.3, 0.4]), "roughness": np.array([0.25, 0.25, 0.25, 0.25])}
        datasets.boost_weights(w, ["semantic:sand=2.5"], names)
        np.testing.assert_allclose(w["semantic"], [0.1, 0.2, 0.75, 0.4])
        np.testing.assert_allclose(w["roughness"], [0.25] * 4)
        for bad in ["semantic:gravel=2", "depth:sand=2", "semantic:sand=0", "semantic:sand=x", "semantic:sand"]:
            with self.assertRaises(ValueError, msg=bad):
                datasets.boost_weights({"semantic": np.ones(4)}, [bad], names)

    def test_parse_class_factor_names_the_flag(self):
        names = {"semantic": ["soil", "bedrock", "sand", "big_rock"]}
        self.assertEqual(datasets.parse_class_factor("semantic:sand=3", "--edge-boost", ["semantic"], names),
                         ("semantic", 2, 3.0))
        with self.assertRaisesRegex(ValueError, "--edge-boost"):
            datasets.parse_class_factor("semantic:sand=-1", "--edge-boost", ["semantic"], names)

    def test_edge_band_straddles_the_edge_within_the_radius(self):
        row = np.array([[[0, 0, 0, 2, 2, 2, 2]]], np.uint8)
        self.assertEqual(np.nonzero(datasets.edge_band(row, 2, 1)[0, 0])[0].tolist(), [2, 3])
        self.assertEqual(np.nonzero(datasets.edge_band(row, 2, 2)[0, 0])[0].tolist(), [1, 2, 3, 4])
        # No class edge, no band; the class absent or everywhere alike.
        self.assertFalse(datasets.edge_band(np.zeros((2, 5, 5), np.uint8), 2, 3).any())
        self.assertFalse(datasets.edge_band(np.full((1, 4, 4), 2, np.uint8), 2, 3).any())

    def test_edge_band_window_is_square_and_ignore_marks_neither_side(self):
        lab = np.zeros((1, 3, 3), np.uint8)
        lab[0, 0, 0] = 2
        band = datasets.edge_band(lab, 2, 1)[0]
        # The diagonal neighbour is in the window; (2, 2) is two cells away on both axes.
        self.assertEqual(band.tolist(), [[True, True, False], [True, True, False], [False, False, False]])
        gap = np.array([[[0, datasets.IGNORE, 2]]], np.uint8)
        self.assertFalse(datasets.edge_band(gap, 2, 1).any())
        self.assertEqual(datasets.edge_band(gap, 2, 2)[0, 0].tolist(), [True, False, True])


if __name__ == "__main__":
    unittest.main()
