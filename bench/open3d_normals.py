#!/usr/bin/env python3
"""Times Open3D's normal estimation on an organised cloud written by `regolith run`.

Same cloud as the core (points_mm.npy, base_link, invalid = INT32_MIN), the authors'
parameters: KDTreeSearchParamHybrid(radius=0.1 m, max_nn=30), oriented to +Z. Prints JSON
with the fastest and median time of N runs, and the slope of the Open3D normals against the
core's (slope_deg.npy) so the two are known to do the same job.
"""
import argparse
import json
import os
import statistics
import sys
import time

import numpy as np


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("dir", help="output directory of `regolith run`")
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--threads", type=int, default=0, help="0 = Open3D default (all cores)")
    args = ap.parse_args()
    if args.threads:
        os.environ["OMP_NUM_THREADS"] = str(args.threads)
    import open3d as o3d  # after OMP_NUM_THREADS

    pts = np.load(os.path.join(args.dir, "points_mm.npy"))
    h, w, _ = pts.shape
    flat = pts.reshape(-1, 3)
    valid = flat[:, 0] != np.iinfo(np.int32).min
    xyz = flat[valid].astype(np.float64) / 1000.0
    times = []
    normals = None
    for _ in range(args.runs):
        pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(xyz))
        t0 = time.perf_counter()
        pc.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=0.1, max_nn=30))
        pc.orient_normals_to_align_with_direction(np.array([0.0, 0.0, 1.0]))
        times.append((time.perf_counter() - t0) * 1e3)
        normals = np.asarray(pc.normals)
    o3d_slope = np.degrees(np.arccos(np.clip(normals[:, 2], -1.0, 1.0)))
    core = np.load(os.path.join(args.dir, "slope_deg.npy")).reshape(-1)[valid]
    both = np.isfinite(core)
    diff = np.abs(o3d_slope[both] - core[both])
    out = {
        "open3d_version": o3d.__version__,
        "points": int(valid.sum()),
        "threads": args.threads or os.cpu_count(),
        "runs": args.runs,
        "fastest_ms": min(times),
        "median_ms": statistics.median(times),
        "slope_diff_vs_core_deg": {
            "median": float(np.median(diff)),
            "p95": float(np.percentile(diff, 95)),
        },
    }
    if os.path.exists(os.path.join(args.dir, "true_slope_deg.npy")):
        truth = np.load(os.path.join(args.dir, "true_slope_deg.npy")).reshape(-1)[valid]
        e = np.abs(o3d_slope - truth)
        out["open3d_slope_error_vs_truth_deg"] = {"median": float(np.median(e)), "p95": float(np.percentile(e, 95))}
    json.dump(out, sys.stdout, indent=1)
    print()
    return 0


if __name__ == "__main__":
    sys.exit(main())
