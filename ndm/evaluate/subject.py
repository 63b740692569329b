"""Evaluation of one method on one cohort's evaluation split: per-subject metrics, registration, volumes.

``evaluate_method`` takes the list of cases (subject, phase, split, ground-truth folder, reconstruction
folder) and writes three per-subject tables (atomically):

- metrics: ``method, subject, phase, split, surface`` + ``METRICS`` (``mesh_metrics`` of each
  reconstructed surface against its ground truth: CD, EMD, P2F, NC, ENF, SI, HD95, the CD's sampling
  floor, the dense two-sided surface distance and the paper-convention CD);
- registration: ``method, subject, split, surface, cd_mm, emd_1000_mm, p2f_mm`` (subjects with both phases;
  ``ndm.evaluate.registration``);
- volumes: ``method, subject, phase, split, lv_blood_ml, lv_myo_ml, rv_blood_ml, lv_length_mm`` (capped meshes;
  ``ndm.evaluate.clinical``).

The surface comparisons (the exact 3,000-point EMD costs seconds each) are spread over ``workers``
processes when ``workers > 1``.
"""

from __future__ import annotations

import logging
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import pandas as pd

from ndm.anatomy import SURFACES
from ndm.evaluate.clinical import VOLUMES, mesh_volumes, voxel_volumes
from ndm.evaluate.metrics import mesh_metrics
from ndm.evaluate.registration import REGISTRATION_METRICS, register_surface
from ndm.io.atomic import atomic_path
from ndm.io.mesh import load_mesh
from ndm.io.nifti import load_label_map

log = logging.getLogger(__name__)

#: Metric columns of the per-subject table, in order.
METRICS: tuple[str, ...] = ("cd_mm", "emd_mm", "p2f_mm", "nc", "enf", "si", "hd95_mm", "cd_floor_mm", "s2s_mean_mm",
                            "s2s_p95_mm", "cd_paper_mm2")
METRIC_KEYS: tuple[str, ...] = ("method", "subject", "phase", "split", "surface")
REGISTRATION_KEYS: tuple[str, ...] = ("method", "subject", "split", "surface")
VOLUME_KEYS: tuple[str, ...] = ("method", "subject", "phase", "split")


def _metrics_task(task: dict) -> dict:
    start = time.perf_counter()
    values = mesh_metrics(load_mesh(task["rec"]), load_mesh(task["gt"]), n_points=task["n_points"],
                          seed=task["seed"])
    return {**task["keys"], **values, "_seconds": time.perf_counter() - start}


def _registration_task(task: dict) -> dict:
    start = time.perf_counter()
    try:
        values = register_surface(load_mesh(task["gt_ed"]), load_mesh(task["gt_es"]), load_mesh(task["rec_ed"]),
                                  load_mesh(task["rec_es"]), n_points=task["n_points"], seed=task["seed"],
                                  residual=task["residual"])
    except ValueError as err:  # no vertex correspondence (e.g. a baseline with per-phase topology)
        logging.getLogger(__name__).warning("%s %s %s: %s", task["keys"]["method"], task["keys"]["subject"],
                                            task["keys"]["surface"], err)
        values = {k: float("nan") for k in REGISTRATION_METRICS}
    return {**task["keys"], **values, "_seconds": time.perf_counter() - start}


def _run(tasks: list[tuple], workers: int) -> list[dict]:
    """Run ``(function, task)`` pairs, in order, in ``workers`` processes (or here when 1)."""
    if workers <= 1 or len(tasks) <= 1:
        return [fn(task) for fn, task in tasks]
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures = [pool.submit(fn, task) for fn, task in tasks]
        return [f.result() for f in futures]


def _write_csv(frame: pd.DataFrame, path: str | Path) -> None:
    with atomic_path(path) as tmp:
        frame.to_csv(tmp, index=False, float_format="%.6g")


def evaluate_method(method: str, cases: list[dict], metrics_csv: str | Path, registration_csv: str | Path,
                    volumes_csv: str | Path, n_points: int = 3000, seed: int = 0, residual: bool = True,
                    workers: int = 1) -> None:
    """Per-subject metrics, registration and capped-mesh volumes of one method (see the module docstring).

    Args:
        method: method name written in the ``method`` column.
        cases: dicts with ``subject, phase, split, gt_dir, recon_dir`` (folders holding ``lv_endo.vtp``,
            ``lv_epi.vtp``, ``rv.vtp``).
        metrics_csv, registration_csv, volumes_csv: output tables.
        n_points: surface samples per mesh; seed: sampling seed.
        residual: registration keeps the ED residual offset (``ndm.evaluate.registration``).
        workers: processes for the surface comparisons.
    """
    tasks: list[tuple] = []
    for case in cases:
        for surface in SURFACES:
            keys = {"method": method, "subject": case["subject"], "phase": case["phase"], "split": case["split"],
                    "surface": surface}
            tasks.append((_metrics_task, {"keys": keys, "gt": str(Path(case["gt_dir"]) / f"{surface}.vtp"),
                                          "rec": str(Path(case["recon_dir"]) / f"{surface}.vtp"),
                                          "n_points": n_points, "seed": seed}))
    by_subject: dict[str, dict[str, dict]] = {}
    for case in cases:
        by_subject.setdefault(case["subject"], {})[case["phase"]] = case
    for subject, phases in by_subject.items():
        if "ED" not in phases or "ES" not in phases:
            log.info("%s: %s lacks ED or ES; no registration", method, subject)
            continue
        ed, es = phases["ED"], phases["ES"]
        for surface in SURFACES:
            keys = {"method": method, "subject": subject, "split": ed["split"], "surface": surface}
            tasks.append((_registration_task, {
                "keys": keys, "n_points": n_points, "seed": seed, "residual": residual,
                "gt_ed": str(Path(ed["gt_dir"]) / f"{surface}.vtp"),
                "gt_es": str(Path(es["gt_dir"]) / f"{surface}.vtp"),
                "rec_ed": str(Path(ed["recon_dir"]) / f"{surface}.vtp"),
                "rec_es": str(Path(es["recon_dir"]) / f"{surface}.vtp")}))
    log.info("%s: %d cases, %d surface comparisons on %d worker(s)", method, len(cases), len(tasks), workers)
    start = time.perf_counter()
    results = _run(tasks, workers)
    n_metric = sum(1 for fn, _ in tasks if fn is _metrics_task)
    metric_rows, reg_rows = results[:n_metric], results[n_metric:]
    for row in metric_rows:
        log.info("metrics %s %s %s: CD %.3f mm, EMD %.3f mm, P2F %.3f mm (%.1f s)", row["subject"], row["phase"],
                 row["surface"], row["cd_mm"], row["emd_mm"], row["p2f_mm"], row["_seconds"])
    for row in reg_rows:
        log.info("registration %s %s: CD %.3f mm (%.1f s)", row["subject"], row["surface"], row["cd_mm"],
                 row["_seconds"])
    log.info("%s: surface comparisons took %.1f s", method, time.perf_counter() - start)
    metrics = pd.DataFrame(metric_rows, columns=[*METRIC_KEYS, *METRICS])
    registration = pd.DataFrame(reg_rows, columns=[*REGISTRATION_KEYS, *REGISTRATION_METRICS])
    volume_rows = []
    for case in cases:
        volume_rows.append({"method": method, "subject": case["subject"], "phase": case["phase"],
                            "split": case["split"], **mesh_volumes(case["recon_dir"])})
    volumes = pd.DataFrame(volume_rows, columns=[*VOLUME_KEYS, *VOLUMES])
    _write_csv(metrics, metrics_csv)
    _write_csv(registration, registration_csv)
    _write_csv(volumes, volumes_csv)


def truth_volumes(cases: list[dict], labels, gt_mesh_volumes: bool = True) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Voxel-count volumes of the label maps, and capped volumes of the ground-truth meshes.

    Args:
        cases: dicts with ``subject, phase, split, mask`` (and ``gt_dir`` for the mesh volumes).
        labels: the cohort's ``LabelMap``.

    Returns:
        ``(voxels, meshes)``: ``subject, phase, split`` + ``VOLUMES`` each (``meshes`` with ``method = "gt_mesh"``,
        empty when ``gt_mesh_volumes`` is false).
    """
    voxels, meshes = [], []
    for case in cases:
        keys = {"subject": case["subject"], "phase": case["phase"], "split": case["split"]}
        voxels.append({**keys, **voxel_volumes(load_label_map(case["mask"]), labels)})
        if gt_mesh_volumes:
            meshes.append({"method": "gt_mesh", **keys, **mesh_volumes(case["gt_dir"])})
    return (pd.DataFrame(voxels, columns=["subject", "phase", "split", *VOLUMES]),
            pd.DataFrame(meshes, columns=[*VOLUME_KEYS, *VOLUMES]))


def read_tables(paths: list[str | Path]) -> pd.DataFrame:
    """Concatenate CSV tables (empty ones included), keeping the first one's columns."""
    frames = [pd.read_csv(p, dtype={"subject": str}) for p in paths]
    frames = [f for f in frames if len(f.columns)]
    if not frames:
        return pd.DataFrame()
    return pd.concat(frames, ignore_index=True) if len(frames) > 1 else frames[0]

