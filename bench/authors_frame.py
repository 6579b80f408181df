#!/usr/bin/env python3
"""The authors' whole frame (their public ROS 2 Python package, as ../shared/seed-facts.md
describes it), in one process, single thread, on one RGB-D frame; each stage and the whole
frame timed (median and fastest of --runs after --warmup), start-up timed separately.

  python3 bench/authors_frame.py --rgb RGB.png --depth DEPTH.png --camera CAMERA.json \
      --semantic SEM64.onnx --roughness ROUGH64.onnx [--warmup 1] [--runs 5] [--json OUT.json]

The frame is the working frame Regolith processes (256x256: bench/hybrid_vs_authors.sh
passes the one `runner/examples/hybrid_frame.rs --export-working` writes), with Regolith's
camera file (intrinsics, camera_to_base_link). The networks are two fp32 UNet with 64
initial features (31.0 M parameters each) exported by training/export_random.py with random
weights: their outputs are meaningless, their cost is the authors' (timing only).

Stages, in the order their nodes run them on a frame:
  appearance node: `preprocess` (RGB / 255, NCHW float32; their Resize to 256x256 is a
    no-op on a 256x256 frame), `semantic_unet` and `roughness_unet` (onnxruntime fp32, one
    intra- and one inter-op thread; their node used PyTorch, which measured slower),
    `appearance_cost` (per net: argmax and a per-pixel Python loop 1 - r[class] * p(class)
    with Tables 1 and 2; then 0.5 semantic + 0.5 roughness);
  geometry node: `point_cloud` (Open3D RGBD image -> point cloud with the frame's
    intrinsics, then the camera_to_base_link transform), `normals` (estimate_normals with
    KDTreeSearchParamHybrid(radius=0.1, max_nn=30), orient_normals_to_align_with_direction
    ([0, 0, 1])), `slope` (arccos of n . z over |n|), `slope_cost` (per-point Python loop over
    Equation 1's branches, theirs: `angle <= t_soft` first), `geometry_grid` (256x256 cells,
    resolution min(extent) / 256 of this frame, per-point Python loop summing cost and count,
    mean of the non-empty cells, then the 0..255 map);
  final node: `appearance_projection` (per-pixel Python loop through the geometry node's
    point -> cell indices, mean per cell), `appearance_fill` (cells empty in the appearance
    map but not in the geometry map get the mean of the non-zero cells in a window of radius
    10 cells, passes repeated with the radius grown by 5 while some stay empty, at most 5
    fruitless passes), `hybrid_fusion` (0.5 geometry + 0.5 appearance).
The whole frame is the sum of these stages (they run one after the other). Also timed but
not in the whole frame: `appearance_node_projection`, the appearance node's own pixel-plane
re-projection (`transform_cmap`: a 3x4 pseudo-inverse per-pixel Python loop), whose result
the facts do not say the final map uses.

Left out on purpose (the facts list them as defects): the wrong quaternion term, the planar
depth turned into range, the count channel that adds the cost, the uint8 wrap of cell
indices before the clip, the 0..255 cast into int8; where a defect would change the work
done, the correct version is timed. Their per-pixel appearance loop wrote into a torch
tensor (slower than the numpy array used here). Every choice here makes their frame cheaper
or equal, never dearer.
"""
import time

T_START = time.perf_counter()

import argparse  # noqa: E402
import json  # noqa: E402
import os  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
from math import pi  # noqa: E402

# One thread everywhere: Open3D (OpenMP) reads this at import.
os.environ["OMP_NUM_THREADS"] = "1"

import numpy as np  # noqa: E402

T0_IMPORT = time.perf_counter()
import onnxruntime as ort  # noqa: E402
import open3d as o3d  # noqa: E402

T1_IMPORT = time.perf_counter()

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from onnxruntime_time import session  # noqa: E402  (1 intra-op, 1 inter-op thread)

CELLS = 256
SEMANTIC_R = {0: 0.8, 1: 0.7, 2: 0.5, 3: 0.0}
ROUGHNESS_R = {0: 0.85, 1: 0.6, 2: 0.4, 3: 0.1}
W_SEMANTIC, W_ROUGHNESS = 0.5, 0.5
W_GEOMETRY, W_APPEARANCE = 0.5, 0.5
T_SOFT, T = 30 * pi / 180, 70 * pi / 180
FILL_RADIUS, FILL_GROWTH, FILL_TRIES = 10, 5, 5


def camera_matrix(cam):
    """4x4 camera_to_base_link from Regolith's camera file (matrix or quaternion xyzw)."""
    c = cam["camera_to_base_link"]
    rot = c["rotation"]
    if "matrix" in rot:
        r = np.array(rot["matrix"], dtype=np.float64)
    else:
        x, y, z, w = rot["quaternion_xyzw"]
        r = np.array([
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ])
    m = np.eye(4)
    m[:3, :3] = r
    m[:3, 3] = c["translation_m"]
    return m


# ---------------------------------------------------------------- appearance node
def preprocess(rgb):
    return np.ascontiguousarray((rgb.astype(np.float32) / 255.0).transpose(2, 0, 1)[None])


def run_net(sess, x):
    return sess.run(None, {sess.get_inputs()[0].name: x})[0][0]  # (4, H, W) probabilities


def cost_map(prob, reductions):
    """Their per-pixel loop: 1 - r[class] * p(class)."""
    classes = np.argmax(prob, axis=0)
    out = np.ones(classes.shape, dtype=np.float32)
    for i, row in enumerate(classes):
        for j, el in enumerate(row):
            out[i, j] = out[i, j] - reductions[el] * prob[el, i, j]
    return out


def appearance_costs(sem_prob, rough_prob):
    return W_SEMANTIC * cost_map(sem_prob, SEMANTIC_R) + W_ROUGHNESS * cost_map(rough_prob, ROUGHNESS_R)


def appearance_node_projection(app, intr, cam_to_base):
    """Their appearance node's own projection: pixel (i, j, 1) through the pseudo-inverse of
    the 3x4 camera matrix and the camera pose, one matmul per pixel, then a 256x256 grid."""
    (fx, fy), (cx, cy) = intr.get_focal_length(), intr.get_principal_point()
    k = np.array([[fx, 0, 0, cx], [0, fy, 0, cy], [0, 0, 0, 1]])
    tf = cam_to_base @ np.linalg.pinv(k)
    coords = np.zeros((app.shape[0] * app.shape[1], 5))
    index = 0
    for i, row in enumerate(app):
        for j, el in enumerate(row):
            coords[index, 0:4] = tf @ np.array([i, j, 1])
            coords[index, 4] = el
            index += 1
    minx, maxx = coords[:, 0].min(), coords[:, 0].max()
    miny, maxy = coords[:, 1].min(), coords[:, 1].max()
    res = max((maxx - minx) / CELLS, (maxy - miny) / CELLS) or 1.0
    acc = np.zeros((CELLS, CELLS, 2))
    out = np.zeros((CELLS, CELLS))
    for p in coords:
        gx = min(max(int((p[0] - minx) / res), 0), CELLS - 1)
        gy = min(max(int((p[1] - miny) / res), 0), CELLS - 1)
        acc[gx, gy, 0] += p[4]
        acc[gx, gy, 1] += 1
    for i, row in enumerate(out):
        for j, _ in enumerate(row):
            if acc[i, j, 1] > 0:
                out[i, j] = acc[i, j, 0] / acc[i, j, 1]
    return out


# ---------------------------------------------------------------- geometry node
def point_cloud(rgb, depth_mm, intr, cam_to_base):
    depth_m = (depth_mm / 1000).astype(np.float32)
    rgbd = o3d.geometry.RGBDImage.create_from_color_and_depth(
        o3d.geometry.Image(rgb), o3d.geometry.Image(depth_m), depth_scale=1.0, depth_trunc=2000.0)
    pc = o3d.geometry.PointCloud.create_from_rgbd_image(rgbd, intr)
    pc.transform(cam_to_base)
    return pc


def normals(pc):
    pc.estimate_normals(search_param=o3d.geometry.KDTreeSearchParamHybrid(radius=0.1, max_nn=30))
    pc.orient_normals_to_align_with_direction([0.0, 0.0, 1.0])
    return np.asarray(pc.normals)


def slopes(n):
    z = np.array([0, 0, 1])
    return np.arccos(np.divide(np.dot(n, z), np.linalg.norm(n, axis=1) * np.linalg.norm(z)))


def slope_costs(angles):
    """Their per-point loop over Equation 1 (a NaN angle keeps the previous point's cost)."""
    out = np.zeros(angles.shape[0])
    cost = 0.0
    for i, angle in enumerate(angles):
        if angle <= T_SOFT:
            cost = 2 / pi * angle
        elif T_SOFT <= angle <= T:
            cost = 1 / T * angle
        elif T < angle < (2 * pi - T):
            cost = 1
        elif (2 * pi - T) <= angle <= (2 * pi - T_SOFT):
            cost = 1 - (angle - (2 * pi - T)) / T
        elif (2 * pi - T_SOFT) <= angle <= 2 * pi:
            cost = 1 - (angle - 3 * pi / 2) / (pi / 2)
        out[i] = cost
    return out


def geometry_grid(xy, costs):
    """256x256 grid over this frame's extent; per-point loop; returns the 0..255 map and each
    point's (row, column) cell."""
    origin = xy.min(axis=0)
    dim = xy.max(axis=0) - origin
    resolution = min(dim[0] / CELLS, dim[1] / CELLS)
    cell = np.clip(np.floor((xy - origin) / resolution).astype(np.int64), 0, CELLS - 1)
    limit = CELLS - 1
    corr = np.zeros((xy.shape[0], 2), dtype=np.int64)
    corr[:, 0] = limit - cell[:, 1]
    corr[:, 1] = cell[:, 0]
    cmap = np.zeros((CELLS, CELLS, 2))
    for i, point in enumerate(cell):
        u = limit - point[1]
        v = point[0]
        cmap[u, v, 0] += costs[i]
        cmap[u, v, 1] += 1
    full = cmap[:, :, 1] > 0
    cmap[full, 0] /= cmap[full, 1]
    return np.floor_divide(cmap[:, :, 0], 1 / 255).astype(np.uint8), corr, resolution


# ---------------------------------------------------------------- final node
def appearance_projection(app, pixel_point, corr):
    """Per-pixel loop: each pixel with a point adds its appearance cost to its cell."""
    acc = np.zeros((CELLS, CELLS, 2))
    for i, row in enumerate(app):
        for j, cost in enumerate(row):
            p = pixel_point[i, j]
            if p < 0:
                continue
            ug, vg = corr[p, 0], corr[p, 1]
            acc[ug, vg, 0] += cost
            acc[ug, vg, 1] += 1
    full = acc[:, :, 1] > 0
    acc[full, 0] /= acc[full, 1]
    return np.copy(acc[:, :, 0])


def fill_cell(cmap, ci, cj, radius):
    window = cmap[max(ci - radius, 0):min(ci + radius, CELLS - 1) + 1,
                  max(cj - radius, 0):min(cj + radius, CELLS - 1) + 1]
    nonzero = window[window > 0]
    return np.sum(window) / nonzero.size if nonzero.size else 0.0


def appearance_fill(app_grid, geom_map):
    """Their window fill: repeated passes over every cell while cells stay empty."""
    radius, count, tries, filled = FILL_RADIUS, 1, 0, 0
    while count > 0 and tries < FILL_TRIES:
        count_past, count = count, 0
        for i, row in enumerate(geom_map):
            for j, _ in enumerate(row):
                if app_grid[i, j] == 0 and geom_map[i, j] > 0:
                    app_grid[i, j] = fill_cell(app_grid, i, j, radius)
                    if app_grid[i, j] > 0:
                        filled += 1
                    else:
                        count += 1
        if count == count_past:
            tries += 1
            radius += FILL_GROWTH
        else:
            tries = 0
    return np.floor_divide(app_grid, 1 / 255).astype(np.uint8), filled


def frame(rgb, depth_mm, intr, cam_to_base, sem, rough):
    """One whole frame; returns {stage: ms} and the outputs."""
    t = {}
    last = time.perf_counter()

    def lap(name):
        nonlocal last
        now = time.perf_counter()
        t[name] = (now - last) * 1e3
        last = now

    x = preprocess(rgb)
    lap("preprocess")
    sp = run_net(sem, x)
    lap("semantic_unet")
    rp = run_net(rough, x)
    lap("roughness_unet")
    app = appearance_costs(sp, rp)
    lap("appearance_cost")
    pc = point_cloud(rgb, depth_mm, intr, cam_to_base)
    # Open3D keeps the points of valid depth in image order: the pixel -> point table.
    valid = ((depth_mm > 0) & (depth_mm / 1000 < 2000.0)).reshape(-1)
    pixel_point = np.full(valid.shape, -1, dtype=np.int64)
    pixel_point[valid] = np.arange(int(valid.sum()))
    pixel_point = pixel_point.reshape(depth_mm.shape)
    if len(pc.points) != int(valid.sum()):
        sys.exit(f"Open3D kept {len(pc.points)} points, {int(valid.sum())} pixels have valid depth")
    lap("point_cloud")
    n = normals(pc)
    lap("normals")
    a = slopes(n)
    lap("slope")
    c = slope_costs(a)
    lap("slope_cost")
    geom_map, corr, resolution = geometry_grid(np.asarray(pc.points)[:, 0:2], c)
    lap("geometry_grid")
    app_grid = appearance_projection(app, pixel_point, corr)
    lap("appearance_projection")
    app_map, filled = appearance_fill(app_grid, geom_map)
    lap("appearance_fill")
    final = W_GEOMETRY * geom_map + W_APPEARANCE * app_map
    lap("hybrid_fusion")
    total = sum(t.values())
    appearance_node_projection(app, intr, cam_to_base)
    lap("appearance_node_projection")
    t["total"] = total
    counts = {
        "points": int(valid.sum()),
        "pixels_slope_nan": int(np.isnan(a).sum()),
        "geometry_cells_nonzero": int((geom_map > 0).sum()),
        "appearance_cells_nonzero": int((app_map > 0).sum()),
        "appearance_cells_filled": filled,
        "hybrid_cells_nonzero": int((final > 0).sum()),
        "grid_resolution_m": float(resolution),
        "open3d_unit_z_normals": int(np.all(n == [0.0, 0.0, 1.0], axis=1).sum()),
    }
    return t, counts, a


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rgb", required=True)
    ap.add_argument("--depth", required=True, help="16-bit PNG, mm, 0 = invalid")
    ap.add_argument("--camera", required=True, help="Regolith camera JSON")
    ap.add_argument("--semantic", required=True, help="fp32 UNet-64 ONNX (semantic)")
    ap.add_argument("--roughness", required=True, help="fp32 UNet-64 ONNX (roughness)")
    ap.add_argument("--warmup", type=int, default=1)
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--json", default=None, help="write the result here (default: stdout)")
    ap.add_argument("--slope-npy", default=None, help="also save the Open3D slope per point (radians)")
    a = ap.parse_args()

    t0 = time.perf_counter()
    cam = json.load(open(a.camera))
    rgb = np.asarray(o3d.io.read_image(a.rgb))[..., :3].copy()
    depth = np.asarray(o3d.io.read_image(a.depth)).copy()
    if depth.dtype != np.uint16 or rgb.dtype != np.uint8:
        sys.exit(f"want 8-bit RGB and 16-bit depth, got {rgb.dtype} and {depth.dtype}")
    h, w = depth.shape
    if rgb.shape[:2] != (h, w) or (cam["width"], cam["height"]) != (w, h):
        sys.exit(f"sizes differ: rgb {rgb.shape[:2]}, depth {(h, w)}, camera {cam['width']}x{cam['height']}")
    if (h, w) != (256, 256):
        sys.exit(f"the authors' networks take 256x256; this frame is {w}x{h} (pass the working frame)")
    if cam.get("depth_scale_mm", 1.0) != 1.0:
        depth = np.round(depth * cam["depth_scale_mm"]).clip(0, 65535).astype(np.uint16)
    intr = o3d.camera.PinholeCameraIntrinsic(w, h, cam["fx"], cam["fy"], cam["cx"], cam["cy"])
    cam_to_base = camera_matrix(cam)
    t1 = time.perf_counter()
    sem, rough = session(a.semantic), session(a.roughness)
    t2 = time.perf_counter()

    runs = []
    counts, a_last = None, None
    for i in range(a.warmup + a.runs):
        t, counts, a_last = frame(rgb, depth, intr, cam_to_base, sem, rough)
        if i >= a.warmup:
            runs.append(t)
    stages = list(runs[0].keys())
    out = {
        "what": "the authors' whole frame (two fp32 UNet-64 in onnxruntime, Open3D normals, their "
                "Python cost, grid and fusion loops), 1 thread; random weights (timing only)",
        "versions": {"python": sys.version.split()[0], "numpy": np.__version__,
                     "onnxruntime": ort.__version__, "open3d": o3d.__version__},
        "frame": {"width": w, "height": h, "rgb": a.rgb, "depth": a.depth, "camera": a.camera},
        "warmup": a.warmup,
        "runs": a.runs,
        "timings_ms": {s: statistics.median(r[s] for r in runs) for s in stages},
        "fastest_ms": {s: min(r[s] for r in runs) for s in stages},
        "not_in_total": ["appearance_node_projection"],
        "startup_ms": {
            "python_to_imports": (T0_IMPORT - T_START) * 1e3,
            "import_onnxruntime_open3d": (T1_IMPORT - T0_IMPORT) * 1e3,
            "read_frame": (t1 - t0) * 1e3,
            "load_two_onnx_sessions": (t2 - t1) * 1e3,
        },
        "counts": counts,
    }
    if a.slope_npy:
        np.save(a.slope_npy, a_last)
    text = json.dumps(out, indent=1)
    if a.json:
        with open(a.json, "w") as f:
            f.write(text + "\n")
    else:
        print(text)


if __name__ == "__main__":
    main()
