#!/usr/bin/env bash
# One training epoch of the paper-sized model (config/paper.yaml: 5,600 input points, point transformer to
# 512 channels in 4 blocks, 3,000 targets per surface, full 50x100 grid) and the inference benchmark, on CUDA.
#
#   bench/gpu_check.sh [--samples N] [--repeat R] [--stage STAGE] [--device cuda|cpu] [--tiny]
#
# --samples  training samples in the epoch (default 64; the paper's epoch is 1,800: 900 subjects x ED/ES,
#            the script also prints that extrapolation)      --repeat  timed inference calls (default 5)
# --stage    the MSL stage trained (default flow: every component on, the most expensive)
# --device cpu --tiny   a dry run of the same code on CPU with the tiny test network (seconds; for CI)
# Inputs are synthetic: one subject of the synthetic generator prepared at 5,600 points, jittered copies.
# Prints s/epoch, samples/s, s per subject-phase inference (forward pass on the device, and the workflow's
# reconstruct() with file IO), and peak GPU memory. Exit 3 (with a message) when CUDA is asked for but absent.
set -euo pipefail
REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
PYTHON="${PYTHON:-$REPO/.venv/bin/python}"
[[ -x "$PYTHON" ]] || PYTHON="$(command -v python3)"
cd "$REPO"
exec "$PYTHON" - "$@" <<'EOF'
import argparse
import atexit
import copy
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

import yaml

parser = argparse.ArgumentParser(prog="bench/gpu_check.sh", description="paper-sized training epoch + inference")
parser.add_argument("--samples", type=int, default=64)
parser.add_argument("--repeat", type=int, default=5)
parser.add_argument("--stage", default="flow")
parser.add_argument("--device", default="cuda", choices=["cuda", "cpu"])
parser.add_argument("--tiny", action="store_true", help="the tiny test network (a dry run of the code path)")
args = parser.parse_args()

import torch  # noqa: E402

if args.device == "cuda" and not torch.cuda.is_available():
    print(f"bench/gpu_check.sh: no CUDA device (torch {torch.__version__}, torch.cuda.is_available() is False). "
          "Install a CUDA build of torch (README, 'GPU': make install TORCH_SPEC=...) on a GPU machine, "
          "or run `bench/gpu_check.sh --device cpu --tiny` for a dry run.", file=sys.stderr)
    sys.exit(3)

import numpy as np  # noqa: E402

from ndm.model import NDMConfig  # noqa: E402
from ndm.prepare.model_inputs import ModelInputs, load_model_inputs  # noqa: E402
from ndm.prepare.pipeline import PreparedPaths, prepare_subject  # noqa: E402
from ndm.prepare.synthetic import DEFAULT_LABELS, generate_subject, write_subject  # noqa: E402
from ndm.reconstruct import cloud_tensors, read_cloud, reconstruct  # noqa: E402
from ndm.prepare.normalise import estimate_frame  # noqa: E402
from ndm.train.checkpoint import load_checkpoint  # noqa: E402
from ndm.train.config import StageSpec, TrainingConfig  # noqa: E402
from ndm.train.loop import train_stage  # noqa: E402


def merged(base: dict, over: dict) -> dict:
    out = copy.deepcopy(base)
    for key, value in over.items():
        out[key] = merged(out[key], value) if isinstance(value, dict) and isinstance(out.get(key), dict) else value
    return out


repo = Path.cwd()
config = merged(yaml.safe_load((repo / "config.yaml").read_text()), yaml.safe_load((repo / "config" / "paper.yaml").read_text()))
if args.tiny:
    sys.path.insert(0, str(repo / "tests"))
    from conftest import tiny_config

    tiny = tiny_config(4)
    config = merged(config, {"model": tiny["model"], "training": tiny["training"],
                             "slicing": {"n_points": tiny["slicing"]["n_points"]},
                             "normalisation": {"n_gt_points": tiny["normalisation"]["n_gt_points"]}})
    config["model"] = tiny["model"]
model_config = config["model"]
training = TrainingConfig.from_dict(config["training"])
n_points = NDMConfig.from_dict(model_config).encoder.n_points
device = torch.device(args.device)
torch.set_num_threads(2)
print(f"device: {torch.cuda.get_device_name(0) if args.device == 'cuda' else 'cpu (2 threads)'}; torch {torch.__version__}; "
      f"{'tiny test network' if args.tiny else 'paper-sized network'}: {n_points} input points, encoder "
      f"{model_config.get('encoder', {}).get('channels')}, {training.n_targets} targets/surface, "
      f"grid {training.resolution or 'model default (50x100)'}, stage {args.stage}", flush=True)

work = Path(tempfile.mkdtemp(prefix="ndm-gpu-check-"))
atexit.register(shutil.rmtree, work, ignore_errors=True)
write_subject(generate_subject(0, 0), work)
paths = PreparedPaths.in_folder(work)
slicing = merged(config["slicing"], {"misalignment_mm": 0.0})
prepare_subject(work / "masks" / "sub-000_ED.nii.gz", DEFAULT_LABELS, paths, slicing, config["normalisation"], 0)
base = load_model_inputs(paths.inputs_npz)
rng = np.random.default_rng(0)


def jittered(sample: ModelInputs) -> ModelInputs:
    """A copy scaled by a few per cent and shifted a little: distinct inputs, the same anatomy."""
    scale, shift = 1 + rng.normal(0, 0.03), rng.normal(0, 0.02, 3).astype(np.float32)
    move = lambda p: (p * scale + shift).astype(np.float32)  # noqa: E731
    return ModelInputs(move(sample.points), sample.surface, sample.view,
                       {k: move(v) for k, v in sample.targets.items()}, sample.scale_per_mm * scale)


train = [jittered(base) for _ in range(args.samples)]
if args.device == "cuda":
    torch.cuda.reset_peak_memory_stats()
stage = StageSpec(args.stage, 1)
training.stages = [stage]
started = time.perf_counter()
checkpoint = train_stage(stage, training, train, [], work / "model.pt", work / "epoch.csv", model_config=model_config,
                         seed=0, device=args.device, threads=2)
if args.device == "cuda":
    torch.cuda.synchronize()
epoch_s = time.perf_counter() - started
peak_train = torch.cuda.max_memory_allocated() / 2**20 if args.device == "cuda" else float("nan")
print(f"training: one epoch of {args.samples} samples (batch {training.batch_size}): {epoch_s:.2f} s/epoch, "
      f"{args.samples / epoch_s:.1f} samples/s"
      + ("" if args.tiny else f"; the paper's 1,800-sample epoch: ~{1800 / args.samples * epoch_s:.0f} s"), flush=True)

# Inference: the forward pass on the device (model loaded once), and the workflow's reconstruct() (CPU, file IO).
model = checkpoint.model.eval().to(device)
cloud, long_axis = read_cloud(paths.points_csv, paths.planes_json)
frame = estimate_frame(cloud, extent=checkpoint.extent, long_axis=long_axis)
points, labels, _ = cloud_tensors(cloud, frame, n_points, 0)
points, labels = points.to(device), labels.to(device)
if args.device == "cuda":
    torch.cuda.reset_peak_memory_stats()
times = []
with torch.no_grad():
    for i in range(args.repeat + 1):
        t0 = time.perf_counter()
        output = model(points, labels, stage=checkpoint.stage)
        vertices = [output.surfaces[s].vertices.cpu() for s in output.surfaces]
        if args.device == "cuda":
            torch.cuda.synchronize()
        if i:
            times.append(time.perf_counter() - t0)
peak_infer = torch.cuda.max_memory_allocated() / 2**20 if args.device == "cuda" else float("nan")
print(f"inference (forward pass on {args.device}, 3 surfaces at 50x100): {statistics.median(times):.4f} s per "
      f"subject-phase (median of {args.repeat}; min {min(times):.4f})", flush=True)
model.to("cpu")
rec = []
for i in range(args.repeat + 1):
    t0 = time.perf_counter()
    reconstruct(paths.points_csv, work / "model.pt", work / "recon", planes_json=paths.planes_json)
    if i:
        rec.append(time.perf_counter() - t0)
print(f"inference (reconstruct(): read cloud, CPU forward pass, write 5 files): {statistics.median(rec):.4f} s per "
      f"subject-phase (median of {args.repeat})", flush=True)
if args.device == "cuda":
    print(f"peak GPU memory: training {peak_train:.0f} MiB, inference {peak_infer:.0f} MiB")
else:
    import resource

    print(f"peak GPU memory: n/a on cpu (peak RSS {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB)")
EOF
