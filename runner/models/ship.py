"""Quantize trained runs and write the shipped model files and their manifest.

For each `--model RUN_NAME:SHIPPED_NAME`: copies RUNS/RUN_NAME.onnx to files/SHIPPED_NAME.onnx,
quantizes it with regolith-quant on calibration frames from the dataset's TRAIN split only
(`--calib-frames`, spread over the train scenes), compares int8 with float on validation frames,
and writes files/SHIPPED_NAME.rgm (+ the quantizer's report). Then writes files/manifest.json:
the dataset command and seed, each model's recipe and float metrics (from the run's JSON log),
the quantizer's agreement, and the SHA-256 and size of every file.

  python3 runner/models/ship.py --runs /work/runs --data /work/data/sim670 \
      --model mt8_improved:appearance_mt8 --quant target/release/regolith-quant

A model trained on several datasets (train_unet.py --data A --data B) takes one `--data` per
dataset and one count per dataset in `--calib-frames` / `--eval-frames` (comma lists, e.g.
`24,8`): each dataset's frames are spread over its own split, and named with a letter per
dataset (`a0042.png`, `b0042.png`) in the quantizer's folders.

With `--append`, the models named are added to the existing manifest (the others and their
files are kept), each entry with its own `dataset` and `calibration` record: `--calib-dir`
names a folder of calibration frames at the model's input size (used as given, no val
check), `--dataset-command` says how the training frames were made.
"""
import argparse
import hashlib
import json
import os
import shutil
import subprocess
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
FILES = os.path.join(HERE, "files")


def sha256(path):
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for b in iter(lambda: f.read(1 << 20), b""):
            h.update(b)
    return h.hexdigest()


def spread(ids, n):
    """n ids spread evenly over the sorted list (so over many scenes: ids are scene-ordered)."""
    ids = sorted(ids)
    if n >= len(ids):
        return ids
    return [ids[(2 * k + 1) * len(ids) // (2 * n)] for k in range(n)]


def copy_frames(data, ids, dst, prefix=""):
    os.makedirs(dst, exist_ok=True)
    for i in ids:
        shutil.copy(os.path.join(data, "rgb", f"{i:04d}.png"), os.path.join(dst, f"{prefix}{i:04d}.png"))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs")
    ap.add_argument("--data", action="append", default=[],
                    help="dataset folder; repeat for a model trained on several")
    ap.add_argument("--model", action="append", default=[], metavar="RUN:NAME",
                    help="none: keep the files and manifest, only merge --extra into it")
    ap.add_argument("--quant", help="the regolith-quant binary")
    ap.add_argument("--calib-frames", default="32", help="per --data, comma-separated")
    ap.add_argument("--eval-frames", default="16", help="per --data, comma-separated")
    ap.add_argument("--dataset-command", default="regolith dataset --seed 1 --out DATA  (670 frames, 1024 -> 256)")
    ap.add_argument("--append", action="store_true",
                    help="add the --model entries to the existing manifest instead of rewriting it")
    ap.add_argument("--calib-dir", help="with --append: the calibration frames (PNG, the model's input size)")
    ap.add_argument("--calib-command", default=None,
                    help="with --append: how --calib-dir was made (recorded in the manifest)")
    ap.add_argument("--extra", action="append", default=[],
                    help="NAME=FILE.json (a regolith eval metrics.json) merged into the manifest under NAME, "
                         "without its list of written files")
    a = ap.parse_args()
    if not a.model:
        path = os.path.join(FILES, "manifest.json")
        manifest = json.load(open(path))
        for extra in a.extra:
            k, p = extra.split("=", 1)
            manifest[k] = {kk: v for kk, v in json.load(open(p)).items() if kk != "files"}
        with open(path, "w") as fh:
            json.dump(manifest, fh, indent=1)
            fh.write("\n")
        return
    if a.append:
        append(a)
        return
    if not (a.runs and a.data and a.quant):
        ap.error("--model needs --runs, --data and --quant")
    counts = [[int(n) for n in c.split(",")] for c in (a.calib_frames, a.eval_frames)]
    if any(len(c) != len(a.data) for c in counts):
        ap.error("--calib-frames and --eval-frames need one count per --data")
    datasets, calibrations = [], []
    with tempfile.TemporaryDirectory() as tmp:
        calib = os.path.join(tmp, "calib")
        ev = os.path.join(tmp, "eval")
        for k, data in enumerate(a.data):
            splits = json.load(open(os.path.join(data, "splits.json")))
            dataset = json.load(open(os.path.join(data, "dataset.json")))
            calib_ids = spread(splits["train"], counts[0][k])
            eval_ids = spread(splits["val"], counts[1][k])
            # One dataset: the frames keep their names (the blobs shipped before this option).
            prefix = chr(ord("a") + k) if len(a.data) > 1 else ""
            copy_frames(data, calib_ids, calib, prefix)
            copy_frames(data, eval_ids, ev, prefix)
            datasets.append({"options": dataset, "splits": {s: len(splits[s]) for s in ("train", "val", "test")}})
            calibrations.append({"split": "train", "frame_ids": calib_ids, "eval_split": "val",
                                 "eval_frame_ids": eval_ids, "prefix": prefix})
        one = len(a.data) == 1
        manifest = {
            "about": "The shipped appearance models of regolith-models (embedded in the runner). Regenerate: "
                     "runner/models/README.md.",
            "dataset": dict(command=a.dataset_command, **datasets[0]) if one
            else {"command": a.dataset_command, "datasets": datasets},
            "calibration": {k: v for k, v in calibrations[0].items() if k != "prefix"} if one
            else {"datasets": calibrations},
            "models": [],
            "files": {},
        }
        os.makedirs(FILES, exist_ok=True)
        for spec in a.model:
            run, name = spec.split(":")
            log = json.load(open(os.path.join(a.runs, run + ".json")))
            quantize(a, run, name, ["--calib", calib, "--eval", ev])
            manifest["models"].append(model_entry(name, run, log, os.path.join(FILES, name + ".report.json")))
    write_manifest(manifest)


def quantize(a, run, name, frames):
    """Copies RUNS/run.onnx to files/name.onnx and quantizes it into files/name.rgm (and its
    report) with regolith-quant; `frames` are its --calib / --eval options."""
    onnx = os.path.join(FILES, name + ".onnx")
    shutil.copy(os.path.join(a.runs, run + ".onnx"), onnx)
    blob = os.path.join(FILES, name + ".rgm")
    subprocess.run([a.quant, "--onnx", onnx, *frames, "--out", blob], check=True)


def model_entry(name, run, log, report_path):
    report = json.load(open(report_path))
    return {
        "name": name,
        "run": run,
        "heads": ",".join(f"{t}:{c}" for t, c in log["heads"]),
        "features": log["features"],
        "parameters": log["parameters"],
        "macs_256": log["macs_256"],
        "recipe": log["recipe"],
        "settings": log["settings"],
        "seed": log["seed"],
        "torch": log["torch"],
        "epochs_done": len(log["epochs"]),
        "train_wall_s": log["train_wall_s"],
        "float_metrics": {s: {t: {k: v[k] for k in ("pixel_accuracy", "miou", "iou")} for t, v in log[s].items()}
                          for s in ("val", "test") if s in log},
        "quantizer": {k: report[k] for k in ("argmax_agreement", "mean_abs_confidence_diff",
                                             "max_abs_confidence_diff", "arena_len", "total_macs",
                                             "blob_bytes", "method", "eval") if k in report},
    }


def write_manifest(manifest):
    manifest["files"] = {}
    for f in sorted(os.listdir(FILES)):
        if f == "manifest.json":
            continue
        p = os.path.join(FILES, f)
        manifest["files"][f] = {"bytes": os.path.getsize(p), "sha256": sha256(p)}
    with open(os.path.join(FILES, "manifest.json"), "w") as fh:
        json.dump(manifest, fh, indent=1)
        fh.write("\n")
    print(json.dumps(manifest["files"], indent=1))


def append(a):
    """--append: quantize each --model on --calib-dir and add it to the existing manifest."""
    if not (a.runs and a.quant and a.calib_dir and a.model):
        raise SystemExit("--append needs --runs, --quant, --calib-dir and --model")
    manifest = json.load(open(os.path.join(FILES, "manifest.json")))
    calib_ids = sorted(f for f in os.listdir(a.calib_dir) if f.endswith(".png"))
    for spec in a.model:
        run, name = spec.split(":")
        if any(m["name"] == name for m in manifest["models"]):
            raise SystemExit(f"{name} is in the manifest already")
        log = json.load(open(os.path.join(a.runs, run + ".json")))
        quantize(a, run, name, ["--calib", a.calib_dir])
        e = model_entry(name, run, log, os.path.join(FILES, name + ".report.json"))
        e["dataset"] = {"command": a.dataset_command, "data": log.get("data"), "size": log.get("size"),
                        "init": log.get("init")}
        e["calibration"] = {"command": a.calib_command, "frames": calib_ids}
        manifest["models"].append(e)
    write_manifest(manifest)


if __name__ == "__main__":
    main()
