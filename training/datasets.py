"""Training data from one or more dataset roots, in either of two layouts (numpy only).

Regolith layout (`regolith dataset`): `rgb/NNNN.png`, `semantic/NNNN.png`,
`roughness/NNNN.png`, `splits.json` ({"train": [ids], "val": [...], "test": [...]}) and
`stats.json` (class shares of the train split).

AI4Mars layout (Swan et al. 2021, the `msl/` folder of the public release):
`images/edr/NAME.JPG` (8-bit grey Navcam frames, 1024x1024), `labels/train/NAME.png`
(crowd labels), `labels/test/masked-gold-min3-100agree/NAME_merged.png` (expert test labels),
and optionally `images/mxy/NAME_mxy.png` (1 = rover in view) and `images/rng-30m/NAME_range30.png`
(1 = beyond 30 m). Ids: 0 soil, 1 bedrock, 2 sand, 3 big rock, 255 no label -- the same
convention as Regolith's semantic labels. The rover and far-range masks become 255. AI4Mars has
no roughness labels, so its roughness is all 255 (ignored by the loss). Its train labels are the
train split; its test labels are the test split; it has no validation split. Grey images are
repeated to three channels; frames are resized to the working size (area average for RGB,
nearest for labels). Reading JPEG needs Pillow.

Every frame comes back as RGB u8 (H, W, 3) and one u8 label map per task, 255 where unlabelled.
"""
import json
import os

import numpy as np

from pngio import read_png

TASKS = ("semantic", "roughness")
IGNORE = 255
AI4MARS_TEST_DIR = os.path.join("labels", "test", "masked-gold-min3-100agree")


def layout_of(root):
    """'regolith' or 'ai4mars' (raises ValueError for anything else, naming the root)."""
    if os.path.isdir(os.path.join(root, "rgb")) and os.path.isfile(os.path.join(root, "splits.json")):
        return "regolith"
    if os.path.isdir(os.path.join(root, "images", "edr")) and os.path.isdir(os.path.join(root, "labels")):
        return "ai4mars"
    raise ValueError(f"{root}: neither a Regolith dataset (rgb/ + splits.json) nor an AI4Mars root (images/edr + labels/)")


def _read_image(path):
    if path.lower().endswith(".png"):
        return read_png(path)
    from PIL import Image  # JPEG frames (AI4Mars) only

    with Image.open(path) as im:
        return np.asarray(im.convert("L") if im.mode not in ("L", "RGB") else im)


def _to_rgb(img):
    if img.ndim == 2:
        return np.repeat(img[..., None], 3, axis=2)
    return img[..., :3]


def _factors(a, size, what):
    """The integer down-scaling factors (rows, columns) from `a` to size x size."""
    h, w = a.shape[:2]
    if h % size or w % size:
        raise ValueError(f"{what} {w}x{h} is not a multiple of the working size {size}")
    return h // size, w // size


def _resize_rgb(rgb, size):
    if rgb.shape[:2] == (size, size):
        return rgb
    fy, fx = _factors(rgb, size, "image")
    x = rgb.reshape(size, fy, size, fx, 3).astype(np.uint32).sum(axis=(1, 3))
    n = fy * fx
    return ((x + n // 2) // n).astype(np.uint8)


def _resize_label(lab, size):
    if lab.shape[:2] == (size, size):
        return lab
    fy, fx = _factors(lab, size, "label")
    # The centre sample of each block (nearest neighbour): labels are never averaged.
    return lab[fy // 2::fy, fx // 2::fx][:size, :size]


def _regolith_frames(root, split):
    splits = json.load(open(os.path.join(root, "splits.json")))
    ids = splits[split] if split != "all" else sorted(splits["train"] + splits["val"] + splits["test"])
    out = []
    for i in ids:
        name = f"{i:04d}.png"
        labels = {t: os.path.join(root, t, name) for t in TASKS}
        out.append((os.path.join(root, "rgb", name), labels, {}))
    return out


def _ai4mars_frames(root, split):
    if split == "val":
        return []
    dirs = []
    if split in ("train", "all"):
        dirs.append((os.path.join(root, "labels", "train"), ""))
    if split in ("test", "all"):
        dirs.append((os.path.join(root, AI4MARS_TEST_DIR), "_merged"))
    out = []
    for d, suffix in dirs:
        if not os.path.isdir(d):
            continue
        for f in sorted(os.listdir(d)):
            if not f.endswith(suffix + ".png"):
                continue
            stem = f[: len(f) - len(suffix) - 4]
            img = None
            for ext in (".JPG", ".jpg", ".png"):
                p = os.path.join(root, "images", "edr", stem + ext)
                if os.path.isfile(p):
                    img = p
                    break
            if img is None:
                continue  # a label without its image: skipped, as the AI4Mars tools do
            masks = {
                "mxy": os.path.join(root, "images", "mxy", stem + "_mxy.png"),
                "range": os.path.join(root, "images", "rng-30m", stem + "_range30.png"),
            }
            out.append((img, {"semantic": os.path.join(d, f)}, masks))
    return out


def frames(roots, split):
    """(rgb path, {task: label path}, {mask: path}) of every frame of `split` over `roots`."""
    out = []
    for r in roots:
        kind = layout_of(r)
        out += _regolith_frames(r, split) if kind == "regolith" else _ai4mars_frames(r, split)
    return out


def load(roots, split, size=256, tasks=TASKS):
    """RGB (N, size, size, 3) u8 and {task: (N, size, size) u8} for `split` of all `roots`."""
    fs = frames(roots, split)
    rgb = np.zeros((len(fs), size, size, 3), np.uint8)
    labels = {t: np.full((len(fs), size, size), IGNORE, np.uint8) for t in tasks}
    for n, (img, labs, masks) in enumerate(fs):
        rgb[n] = _resize_rgb(_to_rgb(_read_image(img)), size)
        full = None
        for t in tasks:
            p = labs.get(t)
            if p is None or not os.path.isfile(p):
                continue
            lab = _read_image(p)
            if lab.ndim == 3:
                lab = lab[..., 0]
            lab = lab.copy()
            for m in masks.values():
                if os.path.isfile(m):
                    mk = _read_image(m)
                    if mk.shape[:2] != lab.shape:
                        raise ValueError(f"{m}: mask {mk.shape[:2]} does not match label {lab.shape}")
                    lab[(mk[..., 0] if mk.ndim == 3 else mk) > 0] = IGNORE
            lab[lab > 3] = IGNORE
            full = _resize_label(lab, size)
            labels[t][n] = full
    return rgb, labels


def class_weights(labels, classes=4, power=1.0):
    """Weighted Cross Entropy weights proportional to (1 / class share) ** power (power 1: the
    paper's inverse frequency, Section 2.1; 0.5: its square root, a milder balance; 0: equal),
    normalised to sum to 1; a class with no pixel gets weight 0."""
    counts = np.bincount(labels[labels != IGNORE].reshape(-1), minlength=classes)[:classes].astype(np.float64)
    inv = np.where(counts > 0, (counts.sum() / np.maximum(counts, 1)) ** power, 0.0)
    return inv / inv.sum() if inv.sum() > 0 else inv


def parse_class_factor(entry, flag, tasks, class_names):
    """`TASK:CLASS=FACTOR` -> (task, class index, factor). An unknown task or class, or a factor
    that is not a positive number, is a ValueError naming `flag`."""
    task, _, rest = entry.partition(":")
    name, _, factor = rest.partition("=")
    if task not in tasks or name not in class_names.get(task, ()):
        raise ValueError(f"{flag} {entry}: no class {name!r} in task {task!r} (tasks {sorted(tasks)})")
    try:
        f = float(factor)
    except ValueError:
        f = float("nan")
    if not f > 0:
        raise ValueError(f"{flag} {entry}: the factor must be a positive number")
    return task, class_names[task].index(name), f


def boost_weights(weights, boosts, class_names):
    """Applies `--boost TASK:CLASS=FACTOR` entries to per-task weights (`{task: array}`, changed in
    place and returned): CLASS's weight times FACTOR, not renormalised, so the other classes keep
    theirs. An unknown task or class, or a factor that is not a positive number, is a ValueError."""
    for b in boosts:
        task, c, f = parse_class_factor(b, "--boost", weights, class_names)
        weights[task][c] *= f
    return weights


def _dilate(mask, radius, axis):
    """Binary dilation of a bool array along one axis by `radius` cells (zero padding)."""
    out = mask.copy()
    n = mask.shape[axis]
    for d in range(1, min(radius, n - 1) + 1):
        lo = [slice(None)] * mask.ndim
        hi = [slice(None)] * mask.ndim
        lo[axis], hi[axis] = slice(0, n - d), slice(d, n)
        out[tuple(lo)] |= mask[tuple(hi)]
        out[tuple(hi)] |= mask[tuple(lo)]
    return out


def edge_band(labels, cls, radius):
    """The pixels of `labels` (N, H, W) within `radius` pixels (square window, 2 radius + 1 wide)
    of class `cls`'s edge: a labelled pixel is in the band when its window holds both a `cls`
    pixel and a labelled pixel of another class, so the band straddles the edge, both sides.
    IGNORE pixels are never in it and mark neither side. Returns a bool array of the same shape."""
    labelled = labels != IGNORE
    inside = labels == cls
    outside = labelled & ~inside
    near_in, near_out = inside, outside
    for axis in (-2, -1):
        near_in = _dilate(near_in, radius, axis)
        near_out = _dilate(near_out, radius, axis)
    return labelled & near_in & near_out
