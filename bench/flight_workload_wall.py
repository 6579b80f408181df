#!/usr/bin/env python3
"""Wall clock of int8 builds against onnxruntime fp32, one thread, on this machine.

    python3 bench/flight_workload_wall.py [--reps 10] [--frames 5] NAME=FLIGHT_WORKLOAD ...

Each FLIGHT_WORKLOAD is a build of `tests/examples/flight_workload.rs`, e.g.

    RUSTFLAGS="-C target-cpu=native" CARGO_TARGET_DIR=target/native \\
        cargo build --release -p regolith-tests --example flight_workload

For each workload (`unet8`, `shipped`) and repetition the builds run interleaved, with 0
and with --frames frames; a build's time per frame is (fastest run with frames - fastest
run with 0) / frames, so set-up and model checks cancel and the fastest of the
repetitions is the least disturbed by other jobs on a shared machine. Every other
repetition, bench/onnxruntime_time.py times the same models (verify/data/unet8_semantic.onnx,
runner/models/files/appearance_mt8.onnx; 20 runs, one intra- and inter-op thread); its
fastest frame over those calls is the reference. Prints one table row per build.
"""
import argparse
import json
import os
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MODELS = {
    "unet8": os.path.join(ROOT, "verify/data/unet8_semantic.onnx"),
    "shipped": os.path.join(ROOT, "runner/models/files/appearance_mt8.onnx"),
}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--reps", type=int, default=10)
    ap.add_argument("--frames", type=int, default=5)
    ap.add_argument("builds", nargs="+", help="NAME=PATH of a flight_workload binary")
    a = ap.parse_args()
    builds = dict(b.split("=", 1) for b in a.builds)
    best = {(b, w, n): float("inf") for b in builds for w in MODELS for n in (0, a.frames)}
    ort = {w: [] for w in MODELS}
    for r in range(a.reps):
        for w in MODELS:
            for b, path in builds.items():
                for n in (0, a.frames):
                    t = time.perf_counter()
                    subprocess.run([path, w, str(n)], stdout=subprocess.DEVNULL, check=True)
                    best[(b, w, n)] = min(best[(b, w, n)], time.perf_counter() - t)
        if r % 2 == 0:
            out = subprocess.run(
                [sys.executable, os.path.join(ROOT, "bench/onnxruntime_time.py"), "--runs", "20"]
                + list(MODELS.values()),
                capture_output=True, text=True, check=True).stdout
            models = json.loads(out)["models"]
            for w, p in MODELS.items():
                ort[w].append(models[p]["min_ms"])
    print(f"load {open('/proc/loadavg').read().split()[0]}, {a.reps} repetitions, {a.frames} frames")
    print("| workload | build | ms per frame | onnxruntime fp32 ms | ORT / int8 |")
    print("|---|---|---:|---:|---:|")
    for w in MODELS:
        o = min(ort[w])
        for b in builds:
            t = (best[(b, w, a.frames)] - best[(b, w, 0)]) / a.frames * 1000
            print(f"| {w} | {b} | {t:.2f} | {o:.2f} | {o / t:.2f} |")


if __name__ == "__main__":
    main()
