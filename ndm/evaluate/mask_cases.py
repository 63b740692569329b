"""A label map prepared and reconstructed outside the workflow, and each method's CD against its ground truth.

For the checks that need no Snakemake run: the shipped model's card (``ndm.pretrained``) and the real HR label
maps of ``bench/real_masks.py``. Preparation and measurement are the workflow's own (``prepare_subject``, then
``distance_metrics`` with the evaluation's sample count and seed), so the figures equal the evaluation tables'.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ndm.anatomy import SURFACES, LabelMap
from ndm.evaluate.metrics import distance_metrics
from ndm.geometry.intersection import self_intersection
from ndm.io.mesh import load_mesh, triangles
from ndm.io.points import load_points
from ndm.methods import Runner
from ndm.prepare.pipeline import PreparedPaths, prepare_subject
from ndm.reconstruct import read_planes


def mask_case_cd(mask: str | Path, labels: LabelMap, runners: Mapping[str, Runner], out_dir: str | Path,
                 slicing: Mapping[str, Any], normalisation: Mapping[str, Any], seed: int, case: tuple[str, str],
                 n_points: int = 3000, sample_seed: int = 0) -> list[dict[str, Any]]:
    """Prepare ``mask`` into ``out_dir`` (ground truth, cloud, planes) and measure every runner on it.

    Args:
        mask: a label map (NIfTI).
        labels: its structure numbers.
        runners: method name -> ``ndm.methods`` runner.
        out_dir: folder for ``gt/``, ``points.csv``, ``planes.json``, ``input.npz``, ``frame.json``.
        slicing, normalisation, seed: the workflow config's blocks and seed.
        case: ``(subject, phase)``.
        n_points, sample_seed: the evaluation's ``n_points`` and ``seed``.

    Returns:
        One row per method and surface: ``subject, phase, method, surface, cd_mm, p2f_mm, hd95_mm`` (mm) and ``si``
        (``ndm.geometry.intersection.self_intersection`` of the reconstructed surface).
    """
    paths = PreparedPaths.in_folder(out_dir)
    prepare_subject(mask, labels, paths, dict(slicing), dict(normalisation), seed, case)
    cloud, planes = load_points(paths.points_csv), read_planes(paths.planes_json)
    truth = {surface: load_mesh(paths.gt_dir / f"{surface}.vtp") for surface in SURFACES}
    rows = []
    for method, run in runners.items():
        result = run(cloud, planes, str(paths.points_csv))
        for surface in SURFACES:
            rows.append({"subject": case[0], "phase": case[1], "method": method, "surface": surface,
                         **distance_metrics(result.meshes[surface], truth[surface], n_points, sample_seed),
                         "si": self_intersection(*triangles(result.meshes[surface]))})
    return rows
