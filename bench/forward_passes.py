"""Accuracy and cost of the mean of K forward passes of a trained model (``passes`` of the reconstruction), and of
the final alignment to the points (``align``).

Set by ``reconstruct.refined.NAME.passes`` / ``.align`` in the workflow and ``ndm reconstruct --passes K --align A``.

    python bench/forward_passes.py MODEL.pt POINTS_DIR GT_DIR [--passes 1,4,8,16] [--align affine]
                                   [--split-from METRICS.csv] [--out results/bench/forward_passes.csv]

POINTS_DIR holds ``{subject}/{phase}/points.csv`` and ``planes.json`` (a cohort's prepared points, or one level of
the robustness study: ``results/synthetic/robustness/clinical-drawn/points``), GT_DIR the ground-truth meshes
``{subject}/{phase}/{surface}.vtp``; ``--split-from`` keeps the subjects of the test split of an evaluation table.
Each case is reconstructed with every pass count and alignment (``ndm.reconstruct.reconstruct_cloud``, passes over
seeds 0..K-1; ``--align`` a comma list of ``ndm.geometry.alignment.ALIGNMENTS``)
and measured as the evaluation does (3,000-point CD, NC, surface means) with the largest self-intersection.
Prints the means per pass count, alignment and phase, and the wall time per case; writes only ``--out``.
"""

from __future__ import annotations

import argparse
import itertools
import time
from pathlib import Path

import numpy as np
import pandas as pd

from ndm.anatomy import PHASES, SURFACES
from ndm.evaluate.metrics import distance_metrics, normal_consistency, triangles
from ndm.geometry.intersection import self_intersection
from ndm.geometry.sampling import sample_surface
from ndm.io.atomic import write_csv
from ndm.io.mesh import load_mesh
from ndm.io.points import load_points
from ndm.reconstruct import read_planes, reconstruct_cloud
from ndm.refine import RefineSettings
from ndm.train.checkpoint import load_checkpoint

N_POINTS, SEED = 3000, 0
"""The evaluation's samples per surface and seed (config.yaml ``evaluate``)."""


def surface_means(meshes: dict, truth: dict) -> dict[str, float]:
    """Surface-mean CD and NC of reconstructed ``meshes`` against ``truth`` (surface -> mesh, mm), the evaluation's
    samples (reconstruction seed 0, ground truth seed 1)."""
    cd, nc = [], []
    for surface in SURFACES:
        cd.append(distance_metrics(meshes[surface], truth[surface], N_POINTS, SEED)["cd_mm"])
        a, an = sample_surface(*triangles(meshes[surface]), N_POINTS, SEED)
        b, bn = sample_surface(*triangles(truth[surface]), N_POINTS, SEED + 1)
        nc.append(normal_consistency(a, an, b, bn))
    return {"cd_mm": float(np.mean(cd)), "nc": float(np.mean(nc))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("model")
    parser.add_argument("points_dir", type=Path)
    parser.add_argument("gt_dir", type=Path)
    parser.add_argument("--passes", default="1,4,8,16")
    parser.add_argument("--align", default="affine")
    parser.add_argument("--split-from", type=Path)
    parser.add_argument("--out", type=Path, default=Path("results/bench/forward_passes.csv"))
    args = parser.parse_args()
    checkpoint = load_checkpoint(args.model)
    counts = [int(k) for k in args.passes.split(",")]
    alignments = args.align.split(",")
    subjects = sorted(p.name for p in args.points_dir.glob("sub-*"))
    if args.split_from:
        table = pd.read_csv(args.split_from)
        subjects = sorted(set(table.loc[table["split"] == "test", "subject"]) & set(subjects))
    rows = []
    for subject in subjects:
        for phase in PHASES:
            case = args.points_dir / subject / phase
            cloud, planes = load_points(case / "points.csv"), read_planes(case / "planes.json")
            truth = {s: load_mesh(args.gt_dir / subject / phase / f"{s}.vtp") for s in SURFACES}
            for passes, align in itertools.product(counts, alignments):
                start = time.perf_counter()
                result = reconstruct_cloud(cloud, checkpoint, None, RefineSettings(passes=passes, align=align), SEED,
                                           planes, source=str(case))
                seconds = time.perf_counter() - start
                si = max(self_intersection(*triangles(mesh)) for mesh in result.meshes.values())
                rows.append({"subject": subject, "phase": phase, "passes": passes, "align": align,
                             **surface_means(result.meshes, truth), "si": si, "seconds": seconds})
    frame = pd.DataFrame(rows)
    write_csv(args.out, frame)
    keys = ["passes", "align"]
    print(frame.groupby([*keys, "phase"])[["cd_mm", "nc"]].mean().unstack().round(4).to_string())
    print(frame.groupby(keys)[["si", "seconds"]].agg({"si": "max", "seconds": "median"}).round(3).to_string())


if __name__ == "__main__":
    main()
