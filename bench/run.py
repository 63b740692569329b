"""Benchmarks: speed and peak memory of each stage, medians of repeated runs, written to docs/benchmarks.md.

    python bench/run.py [--repeat 5] [--only prepare,inference,...] [--out docs/benchmarks.md] [--scaling]

Each measurement runs in its own process (so its peak RSS is its own) with 2 torch threads. Inputs are made
here: a synthetic subject for preparation, its cloud for inference and fitting, analytic spheres for metrics.

Imports of torch and of ``ndm`` sit inside the functions on purpose: the parent process only orchestrates
(it must not hold torch), and each child imports just what its one benchmark needs, so the peak RSS it
reports is that benchmark's own.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def model_section(config_file: str) -> dict:
    """The ``model:`` section of a workflow config (the sizes the workflow trains)."""
    import yaml

    return dict(yaml.safe_load((REPO / config_file).read_text()).get("model", {}) or {})


def refined_settings(config_file: str = "config.yaml") -> dict:
    """The refinement settings of the workflow's ``ndm_refined`` method (``reconstruct.refined``), without its model."""
    import yaml

    refined = yaml.safe_load((REPO / config_file).read_text())["reconstruct"]["refined"]["ndm_refined"]
    return {k: v for k, v in refined.items() if k != "model"}


def _work_dir() -> Path:
    folder = Path(tempfile.gettempdir()) / "ndm-bench"
    folder.mkdir(exist_ok=True)
    return folder


def _subject(work: Path) -> tuple[Path, Path, Path]:
    """A prepared synthetic subject (mask, cloud, planes), made once."""
    from ndm.prepare.pipeline import PreparedPaths, prepare_subject
    from ndm.prepare.synthetic import DEFAULT_LABELS, generate_subject, write_subject

    mask = work / "masks" / "sub-000_ED.nii.gz"
    if not mask.exists():
        write_subject(generate_subject(0, 0), work)
    out = PreparedPaths.in_folder(work)
    if not out.points_csv.exists():
        prepare_subject(mask, DEFAULT_LABELS, out, {"n_points": 1200, "n_sax": 10,
                        "lax_angles_deg": {"lax4ch": 0, "lax2ch": 60, "lax3ch": 120}}, {}, 0)
    return mask, out.points_csv, out.planes_json


def _model(work: Path, name: str, config: dict) -> Path:
    """An untrained checkpoint of the given size (speed does not depend on the weights)."""
    import torch

    from ndm.model import NDM, NDMConfig
    from ndm.train.checkpoint import Checkpoint

    path = work / f"{name}.pt"
    if not path.exists():
        torch.manual_seed(0)
        Checkpoint(NDM(NDMConfig.from_dict(config)), ["flow"], {}).save(path)
    return path


def measure(name: str, repeat: int) -> dict:
    """Run one benchmark in this process: ``repeat`` timed calls after one warm-up; returns seconds and MB."""
    import resource

    import torch

    torch.set_num_threads(2)
    work = _work_dir()
    mask, points, planes = _subject(work)
    extra: dict = {}
    if name == "prepare":
        from ndm.prepare.pipeline import PreparedPaths, prepare_subject
        from ndm.prepare.synthetic import DEFAULT_LABELS

        out = PreparedPaths(work / "b_gt", work / "b.csv", work / "b.json", work / "b.npz", work / "b_frame.json")
        slicing = {"n_points": 1200, "n_sax": 10, "lax_angles_deg": {"lax4ch": 0, "lax2ch": 60, "lax3ch": 120}}
        call = lambda: prepare_subject(mask, DEFAULT_LABELS, out, slicing, {}, 0)  # noqa: E731
    elif name in ("inference_default", "inference_paper", "inference_refined"):
        from ndm.reconstruct import reconstruct
        from ndm.refine import RefineSettings

        model = _model(work, name, model_section("config/paper.yaml" if name == "inference_paper" else "config.yaml"))
        refine = RefineSettings.from_dict(refined_settings() if name == "inference_refined" else {})
        call = lambda: reconstruct(points, model, work / f"rec_{name}", planes_json=planes, refine=refine)  # noqa: E731
    elif name == "fit":
        from ndm.baselines.fit import fit_cloud
        from ndm.reconstruct import read_cloud

        cloud, axis = read_cloud(points, planes)
        call = lambda: fit_cloud(cloud, long_axis=axis)  # noqa: E731
    elif name.startswith("metrics_"):
        import pyvista as pv

        from ndm.evaluate.metrics import mesh_metrics

        n = int(name.split("_")[1])
        a, b = pv.Icosphere(radius=30.0, nsub=5), pv.Icosphere(radius=32.0, nsub=5)
        call = lambda: mesh_metrics(a, b, n_points=n)  # noqa: E731
    elif name.startswith("train_"):
        from ndm.model import NDM, NDMConfig, ndm_loss
        from ndm.prepare.model_inputs import load_model_inputs
        from ndm.train.data import make_batch
        import numpy as np

        stage = name.split("_", 1)[1]
        torch.manual_seed(0)
        model = NDM(NDMConfig())
        sample = load_model_inputs(work / "input.npz") if (work / "input.npz").exists() else None
        rng = np.random.default_rng(0)
        batch = make_batch([sample, sample], 1024, "dense", 1000, rng)
        optimiser = torch.optim.Adam(model.trainable_parameters(stage), lr=1e-3)

        def call():
            out = model(batch.points, batch.labels, stage=stage, resolution=(25, 50))
            loss, _ = ndm_loss(out, batch.targets, None, stage)
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
        extra["samples_per_step"] = 2
    else:
        raise ValueError(f"unknown benchmark {name}")
    call()
    times = []
    for _ in range(repeat):
        started = time.perf_counter()
        call()
        times.append(time.perf_counter() - started)
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return {"name": name, "median_s": statistics.median(times), "min_s": min(times), "repeat": repeat,
            "peak_rss_mb": peak_mb, **extra}


BENCHMARKS = ["prepare", "inference_default", "inference_refined", "inference_paper", "fit", "metrics_1000",
              "metrics_3000", "train_centre", "train_a1a2", "train_flow"]
BEGIN, END = "<!-- stages:begin -->", "<!-- stages:end -->"


def machine() -> str:
    cpu = "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import torch

    return (f"{platform.node()}: {os.cpu_count()} cores ({cpu}), Python {platform.python_version()}, "
            f"torch {torch.__version__}, 2 torch threads")


def render(results: list[dict], wall: dict[str, float]) -> str:
    rows = ["| benchmark | median (s) | min (s) | peak RSS (MB) | note |", "| --- | --- | --- | --- | --- |"]
    notes = {"prepare": "meshes + slicing + normalisation, one subject-phase (target < 3 s)",
             "inference_default": "config.yaml's model, one subject-phase, 3 surfaces at 50x100 (target < 0.3 s; "
                                  "includes file IO)",
             "inference_refined": "default model + test-time refinement as config.yaml's `ndm_refined` "
                                  f"({refined_settings()['steps']} steps)",
             "inference_paper": "config/paper.yaml's model (5,600 points, 512 channels, dopri5 flow)",
             "fit": "per-subject fitting baseline, one subject-phase",
             "metrics_1000": "all 7 metrics, one surface pair, 1,000 points",
             "metrics_3000": "all 7 metrics, one surface pair, 3,000 points (exact EMD)"}
    for r in results:
        note = notes.get(r["name"], "")
        if r["name"].startswith("train_"):
            note = f"one Adam step, batch 2, training grid 25x50: {2 / r['median_s']:.1f} samples/s"
        rows.append(f"| {r['name']} | {r['median_s']:.3f} | {r['min_s']:.3f} | {r['peak_rss_mb']:.0f} | {note} |")
    text = [BEGIN, f"Machine: {machine()}.", f"Measured {time.strftime('%Y-%m-%d')} by `bench/run.py`"
            " (medians of repeated runs after one warm-up, each benchmark in its own process).", "", *rows]
    if wall:
        text += ["", "| workflow run | wall (s) |", "| --- | --- |"] + [f"| {k} | {v:.0f} |" for k, v in wall.items()]
    return "\n".join(text + [END])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--only", default=",".join(BENCHMARKS))
    parser.add_argument("--out", default=str(REPO / "docs" / "benchmarks.md"))
    parser.add_argument("--one", help=argparse.SUPPRESS)
    parser.add_argument("--wall-json", help="JSON of measured workflow wall times to include")
    parser.add_argument("--scaling", action="store_true",
                        help="also bench/scaling.py: `snakemake --cores 2 prepare` for 10, 20, 40 subjects (minutes)")
    args = parser.parse_args()
    if args.one:
        print(json.dumps(measure(args.one, args.repeat)))
        return
    for stale in _work_dir().glob("*.pt"):  # checkpoints of an earlier model version would not load
        stale.unlink()
    results = []
    for name in args.only.split(","):
        proc = subprocess.run([sys.executable, __file__, "--one", name, "--repeat", str(args.repeat)],
                              capture_output=True, text=True, check=True)
        results.append(json.loads(proc.stdout.strip().splitlines()[-1]))
        print(f"{name}: {results[-1]['median_s']:.3f} s median, {results[-1]['peak_rss_mb']:.0f} MB", flush=True)
    wall = json.loads(Path(args.wall_json).read_text()) if args.wall_json else {}
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import scaling

    scaling.write_section(Path(args.out), render(results, wall), BEGIN, END)  # other sections are kept
    if args.scaling:
        _, section = scaling.measure([10, 20, 40], 1, 2)
        scaling.write_section(Path(args.out), section)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
