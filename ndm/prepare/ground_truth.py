"""One mask -> the three ground-truth meshes on disk (the task behind ``ndm mesh`` and the workflow rule)."""

from __future__ import annotations

from pathlib import Path

import pyvista as pv

from ndm.anatomy import LabelMap
from ndm.io.nifti import LabelVolume, load_label_map
from ndm.prepare.heart_axes import HeartAxes, find_heart_axes
from ndm.prepare.surfaces import extract_surfaces, write_surfaces


def write_ground_truth(mask: str | Path | LabelVolume, labels: LabelMap, out_dir: str | Path,
                       axes: HeartAxes | None = None) -> dict[str, pv.PolyData]:
    """Extract lv_endo / lv_epi / rv in world mm from a mask (a path or a loaded volume) and write
    ``out_dir/*.vtp``. The heart axes are found from the mask unless given.

    Nothing is written unless every surface was extracted.
    """
    volume = mask if isinstance(mask, LabelVolume) else load_label_map(mask)
    surfaces = extract_surfaces(volume, labels, axes or find_heart_axes(volume, labels))
    write_surfaces(surfaces, Path(out_dir))
    return surfaces
