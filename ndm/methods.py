"""Every reconstruction method as one call: a sparse cloud in world mm (and its planes) -> a Reconstruction.

Studies that reconstruct one cloud many times with each method (the robustness study) build a runner once per
method, so a model is loaded once, and call it per cloud. The kinds:

- ``model``: a trained NDM checkpoint (``ndm``, ``ndm_un``, ``nmf``, ...), forward pass, optionally followed
  by test-time refinement (``ndm.refine.RefineSettings``);
- ``template``: the mean training reconstruction adapted by CPD (``ndm.baselines.template``);
- ``fit``: per-subject fitting of the deformable model, no learning (``ndm.baselines.fit``);
- ``mrnet``: the MR-Net baseline's checkpoint (``ndm.baselines.mrnet``).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import pandas as pd

from ndm.baselines.fit import FitSettings, fit_cloud
from ndm.baselines.mrnet import load_mrnet, reconstruct_mrnet
from ndm.baselines.template import Template, template_cloud
from ndm.io.formats import DEFAULT_MESH_FORMAT
from ndm.io.points import load_points
from ndm.model import NDMConfig
from ndm.prepare.normalise import long_axis_from_planes
from ndm.reconstruct import Reconstruction, read_planes, reconstruct_cloud, write_reconstruction
from ndm.refine import RefineSettings
from ndm.train.checkpoint import load_checkpoint

Runner = Callable[[pd.DataFrame, dict | None, str], Reconstruction]
"""``runner(cloud, planes, source)``: cloud (x, y, z mm, surface, view, plane), planes JSON (or None), the
name of the cloud's file for error messages -> the reconstruction in world mm."""

KINDS = ("model", "template", "fit", "mrnet")


def _long_axis(planes: dict | None):
    return long_axis_from_planes(planes) if planes else None


def model_runner(checkpoint: str | Path, refine: RefineSettings | None = None, seed: int = 0) -> Runner:
    """A trained model's forward pass (then refinement, when ``refine`` has steps), the checkpoint loaded once."""
    loaded = load_checkpoint(checkpoint)
    settings = refine or RefineSettings()

    def run(cloud: pd.DataFrame, planes: dict | None, source: str) -> Reconstruction:
        return reconstruct_cloud(cloud, loaded, None, settings, seed, planes, source=source)
    return run


def template_runner(template: str | Path, extent: float) -> Runner:
    """The CPD template baseline with the template read once."""
    loaded = Template.load(template)

    def run(cloud: pd.DataFrame, planes: dict | None, source: str) -> Reconstruction:
        return template_cloud(cloud, loaded, extent, _long_axis(planes), source=source)
    return run


def fit_runner(model_config: dict[str, Any], fit: dict[str, Any], extent: float) -> Runner:
    """The per-subject fitting baseline with the workflow's ``model:`` and ``baselines.fit`` settings."""
    config, settings = NDMConfig.from_dict(model_config), FitSettings(**fit)

    def run(cloud: pd.DataFrame, planes: dict | None, source: str) -> Reconstruction:
        return fit_cloud(cloud, config, settings, extent, _long_axis(planes), source=source)
    return run


def mrnet_runner(checkpoint: str | Path, seed: int = 0) -> Runner:
    """The MR-Net baseline with its checkpoint loaded once."""
    loaded = load_mrnet(checkpoint)

    def run(cloud: pd.DataFrame, planes: dict | None, source: str) -> Reconstruction:
        return reconstruct_mrnet(loaded, cloud, planes, seed=seed, source=source)
    return run


def runner(spec: dict[str, Any]) -> Runner:
    """The runner of a method spec ``{"kind": KIND, ...}`` as the workflow plans it (one of :data:`KINDS`)."""
    kind = spec.get("kind")
    if kind == "model":
        return model_runner(spec["checkpoint"], RefineSettings.from_dict(spec.get("refine") or {}), spec["seed"])
    if kind == "template":
        return template_runner(spec["template"], spec["extent"])
    if kind == "fit":
        return fit_runner(spec["model_config"], spec["fit"], spec["extent"])
    if kind == "mrnet":
        return mrnet_runner(spec["checkpoint"], spec["seed"])
    raise ValueError(f"method kind '{kind}' is unknown; use one of {', '.join(KINDS)}")


def reconstruct_cases(run: Runner, cases: Iterable[tuple[str, str | None, str]],
                      mesh_format: str = DEFAULT_MESH_FORMAT) -> list[float]:
    """Reconstruct ``(points_csv, planes_json or None, out_dir)`` cases with one runner (a model or baseline built
    once), meshes also in ``mesh_format`` (``ndm.reconstruct.write_reconstruction``); returns the seconds each
    took (reading, reconstruction and writing)."""
    seconds = []
    for points_csv, planes_json, out_dir in cases:
        started = time.perf_counter()
        cloud = load_points(points_csv, min_points_per_surface=3)
        write_reconstruction(run(cloud, read_planes(planes_json), str(points_csv)), out_dir, mesh_format)
        seconds.append(time.perf_counter() - started)
    return seconds
