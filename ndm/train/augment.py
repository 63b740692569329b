"""Acquisition augmentation: every training epoch re-draws the acquisition of every training subject.

A training subject-phase keeps what re-slicing needs (``AugmentSource``): its ground-truth meshes and dense
ground-truth samples in world mm, and its heart axes (from the planes JSON of preparation). For epoch ``e``
its acquisition is drawn with ``acquisition_seed(seed, subject, phase, e)`` (``ndm.prepare.acquisition``),
the meshes are cut by the drawn planes (``slice_meshes``: contours at the drawn pixel size, per-slice
breath-hold shifts, noise, a dropped slice, the SAX stack's tilt), and the cloud is normalised by its OWN
frame, estimated as at test time from the cloud and the drawn SAX planes' normal (a tilted stack's normal,
not the LV's own long axis: a real scan gives only the former); the targets follow that frame. The sequence
is seeded and deterministic: the same seed gives the same clouds epoch by epoch, different epochs different
clouds.
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import pyvista as pv

from ndm.anatomy import SURFACES, VIEWS
from ndm.errors import InputError
from ndm.io.mesh import load_mesh
from ndm.prepare.acquisition import acquisition_seed, draw_acquisition
from ndm.prepare.heart_axes import HeartAxes
from ndm.prepare.model_inputs import ModelInputs, load_model_inputs
from ndm.prepare.normalise import DEFAULT_EXTENT, Frame, estimate_frame
from ndm.prepare.slicing import acquisition_planes, slice_meshes
from ndm.train.config import AugmentSettings

log = logging.getLogger(__name__)


@dataclass
class AugmentSource:
    """One training subject-phase in world mm: meshes (surface -> PolyData), dense targets (surface -> (M, 3)),
    heart axes and the fixed model inputs of preparation (used when a draw leaves a surface without points)."""

    subject: str
    phase: str
    meshes: dict[str, pv.PolyData]
    targets_mm: dict[str, np.ndarray]
    axes: HeartAxes
    fixed: ModelInputs

    @classmethod
    def load(cls, subject: str, phase: str, gt_dir: str | Path, planes_json: str | Path, inputs_npz: str | Path,
             frame_json: str | Path) -> "AugmentSource":
        """From preparation's files: ``gt/`` meshes, ``planes.json`` (heart axes), ``input.npz`` + ``frame.json``."""
        planes = json.loads(Path(planes_json).read_text())
        if "heart_axes" not in planes:
            raise InputError(planes_json, "planes JSON has no heart_axes", "rerun preparation of this subject")
        fixed = load_model_inputs(inputs_npz)
        frame = Frame.load(frame_json)
        return cls(subject, phase, {s: load_mesh(Path(gt_dir) / f"{s}.vtp") for s in SURFACES},
                   {s: frame.to_world(t.astype(float)) for s, t in fixed.targets.items()},
                   HeartAxes.from_dict(planes["heart_axes"]), fixed)


def drawn_cloud(source: AugmentSource, settings: AugmentSettings, seed: int, epoch: int
                ) -> tuple[pd.DataFrame, np.ndarray | None]:
    """The sparse labelled cloud (world mm; ``ndm.io.points.COLUMNS``) of ``source`` under its ``epoch`` draw,
    and the ``(3,)`` normal of its SAX planes (None when the draw has none)."""
    draw_seed = acquisition_seed(seed, source.subject, source.phase, epoch)
    acquisition = draw_acquisition(settings.acquisition, source.axes, draw_seed)
    planes = acquisition_planes(source.axes, acquisition, rv_centre=np.asarray(source.meshes["rv"].center_of_mass()))
    sax_normal = next((plane.normal for plane in planes if plane.view == "sax"), None)
    return slice_meshes(source.meshes, planes, acquisition, settings.n_points, draw_seed), sax_normal


def augmented_inputs(source: AugmentSource, settings: AugmentSettings, seed: int, epoch: int,
                     extent: float = DEFAULT_EXTENT) -> ModelInputs:
    """The model inputs of ``source`` under the acquisition drawn for ``epoch`` (see the module docstring).

    Returns:
        ``ModelInputs`` in the cloud's own frame: points ``(N, 3)``, surface and view indices ``(N,)``,
        targets ``(M, 3)`` per surface, and that frame's scale (model units per mm). When the draw leaves
        a surface without points (a very short stack), the fixed inputs of preparation instead.
    """
    cloud, sax_normal = drawn_cloud(source, settings, seed, epoch)
    try:
        frame = estimate_frame(cloud, extent=extent, long_axis=sax_normal,
                               source=f"{source.subject} {source.phase} epoch {epoch}")
    except InputError as err:
        log.info("augmentation of %s %s, epoch %d: %s; using the prepared cloud", source.subject, source.phase,
                 epoch, err)
        return source.fixed
    return ModelInputs(
        points=frame.to_model(cloud[["x", "y", "z"]].to_numpy(float)).astype(np.float32),
        surface=cloud["surface"].map(SURFACES.index).to_numpy(np.int64),
        view=cloud["view"].map(VIEWS.index).to_numpy(np.int64),
        targets={s: frame.to_model(t).astype(np.float32) for s, t in source.targets_mm.items()},
        scale_per_mm=float(frame.scale),
    )


def epoch_inputs(sources: list[AugmentSource], settings: AugmentSettings, seed: int, epoch: int,
                 extent: float = DEFAULT_EXTENT) -> list[ModelInputs]:
    """Every training subject-phase under its acquisition of ``epoch``, in the order of ``sources``."""
    return [augmented_inputs(source, settings, seed, epoch, extent) for source in sources]
