"""One mask -> the three ground-truth meshes on disk (the task behind ``ndm mesh`` and the workflow rule)."""

from __future__ import annotations

from pathlib import Path

import pyvista as pv

from ndm.anatomy import LabelMap
from ndm.io.nifti import load_label_map
from ndm.prepare.heart_axes import find_heart_axes
from ndm.prepare.surfaces import extract_surfaces, write_surfaces


def write_ground_truth(mask: str | Path, labels: LabelMap, out_dir: str | Path) -> dict[str, pv.PolyData]:
    """Read ``mask``, find its heart axes, extract lv_endo / lv_epi / rv in world mm and write ``out_dir/*.vtp``.

    Nothing is written unless every surface was extracted.
    """
    volume = load_label_map(mask)
    surfaces = extract_surfaces(volume, labels, find_heart_axes(volume, labels))
    write_surfaces(surfaces, Path(out_dir))
    return surfaces
