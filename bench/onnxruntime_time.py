#!/usr/bin/env python3
"""Per-frame time of onnxruntime (CPU, fp32) on ONNX UNets, one thread: intra_op_num_threads=1,
inter_op_num_threads=1, sequential execution, all graph optimisations, spinning off.

  python3 bench/onnxruntime_time.py [--image RGB.png] [--warmup 3] [--runs 20] A.onnx [B.onnx ...]

Input: 1 x 3 x H x W float = RGB / 255 (the Regolith export convention); H and W from
--image, else 256x256 seeded noise. Each run is one session.run of one frame, timed with
perf_counter; the median (and min, mean) over --runs after --warmup runs. Prints one JSON object:
{"onnxruntime": version, "threads": 1, "models": {path: {"median_ms": .., ...}}}.
"""
import argparse
import json
import os
import statistics
import sys
import time

import numpy as np
import onnxruntime as ort

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "training"))


def image(path, side):
    if path is None:
        rng = np.random.default_rng(7)
        return rng.integers(0, 256, size=(side, side, 3), dtype=np.uint8)
    from pngio import read_png  # noqa: E402

    px = read_png(path)
    return px[..., :3]


def session(path):
    so = ort.SessionOptions()
    so.intra_op_num_threads = 1
    so.inter_op_num_threads = 1
    so.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    so.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    so.add_session_config_entry("session.intra_op.allow_spinning", "0")
    so.add_session_config_entry("session.inter_op.allow_spinning", "0")
    return ort.InferenceSession(path, sess_options=so, providers=["CPUExecutionProvider"])


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("onnx", nargs="+")
    ap.add_argument("--image", default=None, help="RGB PNG (default: 256x256 seeded noise)")
    ap.add_argument("--warmup", type=int, default=3)
    ap.add_argument("--runs", type=int, default=20)
    a = ap.parse_args()
    hwc = image(a.image, 256)
    x = np.ascontiguousarray(hwc.transpose(2, 0, 1)[None].astype(np.float32) / 255.0)
    out = {"onnxruntime": ort.__version__, "threads": 1, "input_shape": list(x.shape), "models": {}}
    for path in a.onnx:
        s = session(path)
        name = s.get_inputs()[0].name
        for _ in range(a.warmup):
            s.run(None, {name: x})
        times = []
        for _ in range(a.runs):
            t = time.perf_counter()
            s.run(None, {name: x})
            times.append((time.perf_counter() - t) * 1e3)
        out["models"][path] = {
            "median_ms": statistics.median(times),
            "min_ms": min(times),
            "mean_ms": statistics.fmean(times),
            "runs": a.runs,
            "warmup": a.warmup,
        }
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
