"""Segmentation stacks as a scanner writes them, sampled from the analytic heart of ``tests/analytic.py``
(shared by tests/test_stack.py and tests/test_stack_cohort.py; not a test module)."""

from __future__ import annotations

from pathlib import Path

import nibabel as nib
import numpy as np

from analytic import AnalyticHeart
from conftest import REAL
from ndm.anatomy import LabelMap
from ndm.io.nifti import save_label_map

UKBB = LabelMap.preset("ukbb")
PIXEL_MM = 1.8
SLICE_MM = 10.0
LAX_THICKNESS_MM = 7.5
#: Heart-frame heights (mm along the long axis, apex -58, base 22) of the SAX slices: the first and the last
#: hold no structure; the second holds myocardium only (below the cavity's apex at -50).
SAX_HEIGHTS = np.arange(-63.0, 28.0, SLICE_MM)
UKBB_DEMO = REAL / "ukbb-demo1"


def _labels_at(heart: AnalyticHeart, xyz: np.ndarray) -> np.ndarray:
    """UK Biobank numbers (1 LV blood, 2 myocardium, 3 RV) of the analytic heart at ``(N, 3)`` world mm."""
    p = heart.to_heart(xyz)
    below = p[:, 2] <= heart.base_z
    outer = (heart.lv_outer.level(p) <= 1.0) & below
    out = np.zeros(len(p), np.int16)
    out[outer] = 2
    out[(heart.lv_inner.level(p) <= 1.0) & below] = 1
    out[(heart.rv.level(p) <= 1.0) & below & ~outer] = 3
    return out


def scanner_affine(heart: AnalyticHeart, u: np.ndarray, v: np.ndarray, step: np.ndarray, centre: np.ndarray,
                    shape: tuple[int, int]) -> np.ndarray:
    """A scanner's (4, 4) affine: in-plane heart-frame axes ``u``, ``v`` x 1.8 mm, ``step`` (heart frame, mm)
    between slices, pixel (0, 0, 0) placed so the image centre sits at heart-frame ``centre``."""
    affine = np.eye(4)
    affine[:3, 0], affine[:3, 1] = heart.rotation @ (PIXEL_MM * u), heart.rotation @ (PIXEL_MM * v)
    affine[:3, 2] = heart.rotation @ step
    corner = centre - PIXEL_MM * ((shape[0] - 1) / 2 * u + (shape[1] - 1) / 2 * v)
    affine[:3, 3] = heart.rotation @ corner + heart.origin
    return affine


def _sample(heart: AnalyticHeart, affine: np.ndarray, shape: tuple[int, int, int]) -> np.ndarray:
    """The label image of ``shape`` sampled at the pixel centres of ``affine``."""
    ijk = np.indices(shape).reshape(3, -1).T.astype(float)
    return _labels_at(heart, ijk @ affine[:3, :3].T + affine[:3, 3]).reshape(shape)


def in_plane(angle_deg: float, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two orthonormal in-plane axes: ``a``, ``b`` turned by ``angle_deg`` (the scanner's grid is not aligned
    with the heart)."""
    t = np.radians(angle_deg)
    return np.cos(t) * a + np.sin(t) * b, -np.sin(t) * a + np.cos(t) * b


def write_scan(heart: AnalyticHeart, folder, lax_frame_shift_mm: float = 0.0) -> tuple[Path, Path]:
    """``seg_sa.nii.gz`` (64 x 64 x 10, 10 mm apart, normal to the long axis) and ``seg_la_4ch.nii.gz`` (one
    80 x 80 slice through the long axis and the RV direction), both in the world frame, except that the LAX
    file's affine is moved by ``lax_frame_shift_mm`` along its normal (another frame of reference); returns
    their paths."""
    ex, ey, ez = np.eye(3)
    u, v = in_plane(25.0, ex, ey)
    sax_affine = scanner_affine(heart, u, v, SLICE_MM * ez, np.array([0.0, 10.0, SAX_HEIGHTS[0]]), (64, 64))
    u, v = in_plane(15.0, ey, ez)
    lax_affine = scanner_affine(heart, u, v, LAX_THICKNESS_MM * ex, np.array([0.0, 10.0, -18.0]), (80, 80))
    sax, lax = folder / "seg_sa.nii.gz", folder / "seg_la_4ch.nii.gz"
    save_label_map(sax, _sample(heart, sax_affine, (64, 64, len(SAX_HEIGHTS))), sax_affine)
    lax_data = _sample(heart, lax_affine, (80, 80, 1))
    lax_affine[:3, 3] += lax_frame_shift_mm * heart.rotation[:, 0]
    save_label_map(lax, lax_data, lax_affine)
    return sax, lax


def write_flat_stack(path: Path) -> Path:
    """A 4-slice stack whose sform puts every slice at the same place (third column zero), no qform."""
    data = np.zeros((20, 20, 4), np.int16)
    data[5:15, 5:15] = 2
    data[8:12, 8:12] = 1
    data[15:18, 5:15] = 3
    image = nib.Nifti1Image(data, None)
    image.set_sform(np.diag([1.8, 1.8, 0.0, 1.0]), code=1)
    image.set_qform(None, code=0)
    nib.save(image, str(path))
    return path
