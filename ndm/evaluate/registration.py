"""ED -> ES registration through a method's learned vertex correspondence (the paper's Table 2 / Fig. 7).

For one surface of one subject (``warp_points``):

1. ``n_points`` points ``x_i`` are sampled uniformly by area on the ED ground-truth mesh
   (``sample_surface``, seed ``seed``);
2. each ``x_i`` is attached to its nearest vertex ``k(i)`` of the ED reconstruction (kd-tree);
3. it moves by that vertex's displacement: ``x_i' = x_i + (v_ES[k(i)] - v_ED[k(i)])`` (the default,
   ``residual=True``; this is the paper's "vertex displacement", and equals the ES vertex plus the ED
   residual offset ``x_i - v_ED[k(i)]``). With ``residual=False`` the point is replaced by the ES vertex,
   ``x_i' = v_ES[k(i)]``.

The warped ED points are compared with ``n_points`` samples of the ES ground truth (same seed): the Chamfer
distance between the two sets, and P2F from the warped points to the exact ES ground-truth triangles.
The EMD (``emd_1000_mm``) is exact, but of the first ``REGISTRATION_EMD_POINTS`` = 1,000 points of each set
(all of them when ``n_points`` is smaller; the samples are drawn independently, so the first ``m`` are
themselves ``m`` uniform samples): a 3,000-point exact EMD costs about 1.2 s a pair, a third of each method's
evaluation in the default run, for a column the paper's Table 2 does not compare (it reports CD). The EMD of
fewer samples reads higher (its sampling floor grows as ``n`` falls), so its column names the count and is
never compared with the 3,000-point EMD of the reconstruction table.
The ED and ES reconstructions must have the same number of vertices (vertex ``k`` corresponds).
"""

from __future__ import annotations

import numpy as np
import pyvista as pv
from scipy.spatial import cKDTree

from ndm.evaluate.metrics import emd_mm, p2f_mm
from ndm.geometry import chamfer_mm, sample_surface
from ndm.io.mesh import triangles

#: Points of each set in the registration EMD (the first of the ``n_points`` samples).
REGISTRATION_EMD_POINTS = 1000

#: Distance columns of the registration tables.
REGISTRATION_METRICS: tuple[str, ...] = ("cd_mm", "emd_1000_mm", "p2f_mm")


def warp_points(points: np.ndarray, ed_vertices: np.ndarray, es_vertices: np.ndarray,
                residual: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Carry ED points to ES through the nearest ED vertex.

    Args:
        points: ``(n, 3)`` ED points, mm.
        ed_vertices: ``(V, 3)`` ED reconstruction vertices, mm.
        es_vertices: ``(V, 3)`` ES reconstruction vertices, mm (vertex ``k`` corresponds to ED vertex ``k``).
        residual: keep the offset from the ED vertex to the point (``x + d_k``) or not (``v_ES[k]``).

    Returns:
        ``(n, 3)`` warped points and ``(n, 3)`` displacements ``warped - points`` (mm).
    """
    ed_vertices = np.asarray(ed_vertices, dtype=float)
    es_vertices = np.asarray(es_vertices, dtype=float)
    if ed_vertices.shape != es_vertices.shape:
        raise ValueError(f"ED and ES reconstructions differ in vertex count ({len(ed_vertices)} vs "
                         f"{len(es_vertices)}): no vertex correspondence to register through")
    points = np.asarray(points, dtype=float)
    k = cKDTree(ed_vertices).query(points)[1]
    warped = points + (es_vertices[k] - ed_vertices[k]) if residual else es_vertices[k].copy()
    return warped, warped - points


def warp_samples(gt_ed: pv.PolyData, rec_ed: pv.PolyData, rec_es: pv.PolyData, n_points: int = 3000,
                 seed: int = 0, residual: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``n_points`` samples of the ED ground truth, their warped positions and displacements (mm)."""
    ed_pts = sample_surface(*triangles(gt_ed), n_points, seed)[0]
    warped, displacement = warp_points(ed_pts, rec_ed.points, rec_es.points, residual=residual)
    return ed_pts, warped, displacement


def register_surface(gt_ed: pv.PolyData, gt_es: pv.PolyData, rec_ed: pv.PolyData, rec_es: pv.PolyData,
                     n_points: int = 3000, seed: int = 0, residual: bool = True,
                     return_points: bool = False) -> dict:
    """Registration distances of one surface (see the module docstring).

    Returns:
        ``{"cd_mm", "emd_1000_mm", "p2f_mm"}``; with ``return_points`` also ``"ed"`` (the ED samples),
        ``"warped"``, ``"displacement"`` and ``"es"`` (the ES samples), all ``(n, 3)`` arrays.
    """
    ed_pts, warped, displacement = warp_samples(gt_ed, rec_ed, rec_es, n_points, seed, residual)
    es_v, es_f = triangles(gt_es)
    es_pts = sample_surface(es_v, es_f, n_points, seed)[0]
    m = REGISTRATION_EMD_POINTS
    out: dict = {
        "cd_mm": chamfer_mm(warped, es_pts),
        "emd_1000_mm": emd_mm(warped[:m], es_pts[:m]),
        "p2f_mm": p2f_mm(warped, es_v, es_f),
    }
    if return_points:
        out.update(ed=ed_pts, warped=warped, displacement=displacement, es=es_pts)
    return out
