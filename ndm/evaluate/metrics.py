"""Surface-mesh metrics in millimetres: Chamfer, EMD, point-to-face, normal consistency, HD95, ENF, SI.

Every distance is Euclidean, in the units of the input coordinates (world millimetres everywhere in
NDM). Exact definitions, with formulae, are in ``docs/metrics.md``. The geometry they are built on
(sampling, nearest neighbours, point-to-triangle distance, triangle-triangle intersection) lives in
``ndm.geometry``; this module adds the exact EMD (an optimal transport LP solved by the network simplex
of POT, ``ot.emd``), normal consistency, ENF, the sampling floor of the Chamfer distance, the dense
two-sided surface distance, the paper's Chamfer convention and the all-metrics call ``mesh_metrics``.
"""

from __future__ import annotations

import numpy as np
import ot
import pyvista as pv
from scipy.optimize import linear_sum_assignment
from scipy.spatial import cKDTree
from scipy.spatial.distance import cdist

from ndm.geometry import (chamfer_mm, edge_face_pairs, face_normals, hd95_mm, nearest_distances, point_to_mesh_mm,
                          sample_surface, self_intersection)
from ndm.io.mesh import triangles

#: Points per block in the approximate EMD (each block is solved exactly).
EMD_CHUNK = 1000
#: Refinement passes of the approximate EMD.
EMD_PASSES = 6
#: Samples per mesh of the dense two-sided surface distance (``s2s_mean_mm``, ``s2s_p95_mm``).
DENSE_POINTS = 10_000
#: Network-simplex iteration cap of the exact EMD (far above what n = 3,000 needs; hitting it raises).
_EMD_MAX_ITERATIONS = 100_000_000


def _match_blocks(a: np.ndarray, b: np.ndarray, blocks_a: list[np.ndarray], blocks_b: list[np.ndarray],
                  sigma: np.ndarray) -> None:
    """Set ``sigma[blocks_a[k]]`` to the optimal assignment of ``a[blocks_a[k]]`` to ``b[blocks_b[k]]``."""
    for ia, ib in zip(blocks_a, blocks_b):
        rows, cols = linear_sum_assignment(cdist(a[ia], b[ib]))
        sigma[ia[rows]] = ib[cols]


def _exact_emd(a: np.ndarray, b: np.ndarray) -> float:
    """Exact EMD (mm) of two ``(n, 3)`` sets: the optimal transport of uniform weights ``1/n``.

    The transport LP with equal uniform marginals has a permutation among its optimal vertices (Birkhoff),
    so its value is the optimal assignment's mean cost. POT's network simplex (``ot.emd2``) solves it
    exactly, 1.4-13x faster than ``scipy.optimize.linear_sum_assignment`` at n = 3,000 (1.2 against 1.7 s
    on a close pair, 2.0 against 27 s on a far one; the tests check both give the same value).
    """
    weights = np.full(len(a), 1.0 / len(a))
    value, log = ot.emd2(weights, weights, cdist(a, b), numItermax=_EMD_MAX_ITERATIONS, log=True)
    if log["warning"] is not None:
        raise RuntimeError(f"exact EMD did not converge: {log['warning']}")
    return float(value)


def emd_mm(a: np.ndarray, b: np.ndarray, approximate: bool = False) -> float:
    """Earth mover's distance (mm): mean matched distance of the optimal one-to-one assignment.

    ``EMD = min_sigma (1/n) sum_i |a_i - b_sigma(i)|`` over permutations ``sigma``, solved exactly as an
    optimal transport problem (``_exact_emd``: O(n^2) memory, ``8 n^2`` bytes for the cost matrix).

    ``approximate=True`` (for ``n`` beyond ~10,000, where the full matrix is the limit) never builds more
    than an ``EMD_CHUNK x EMD_CHUNK`` matrix: both sets are sorted along the principal axis of their union
    and cut into equal-count slabs matched exactly slab to slab; then ``EMD_PASSES`` refinement passes
    sort the matched pairs by their midpoints along one of the three principal axes (cycling, with the
    block boundaries shifted by half a chunk every other pass) and re-solve each block of pairs exactly.
    A re-solve never increases the cost, and the result is the cost of a valid one-to-one assignment,
    so it is an upper bound of the exact EMD (measured on two independent samplings of a sphere:
    +0.1 % at n = 3,000-4,000, +3 % at n = 10,000). No table reports it under the exact EMD's name.

    Args:
        a: ``(n, 3)`` points, mm.
        b: ``(n, 3)`` points, mm (same ``n``).
        approximate: use the blockwise scheme.
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    if a.shape != b.shape or a.ndim != 2 or a.shape[1] != 3:
        raise ValueError(f"EMD needs two (n, 3) sets of equal size, got {a.shape} and {b.shape}")
    n = len(a)
    if not approximate or n <= EMD_CHUNK:
        return _exact_emd(a, b)
    sigma = np.empty(n, dtype=np.int64)
    both = np.vstack([a, b])
    axes = np.linalg.svd(both - both.mean(axis=0), full_matrices=False)[2]
    slabs = -(-n // EMD_CHUNK)
    _match_blocks(a, b, np.array_split(np.argsort(a @ axes[0]), slabs),
                  np.array_split(np.argsort(b @ axes[0]), slabs), sigma)
    for step in range(EMD_PASSES):
        order = np.argsort((a + b[sigma]) @ axes[step % 3])
        first = EMD_CHUNK // 2 if step % 2 == 0 else EMD_CHUNK
        blocks = np.split(order, np.arange(first, n, EMD_CHUNK))
        _match_blocks(a, b, blocks, [sigma[blk] for blk in blocks], sigma)
    return float(np.linalg.norm(a - b[sigma], axis=1).mean())


def chamfer_paper_mm2(a: np.ndarray, b: np.ndarray) -> float:
    """Chamfer distance in the convention of the NDM authors' released code (mm^2).

    ``mean_a min_b |a - b|^2 + mean_b min_a |b - a|^2``: squared distances, the two directions SUMMED.
    This is ``pytorch3d.loss.chamfer_distance`` with its defaults, which the authors' ``test_ndm.py`` /
    ``train_ndm.py`` (github.com/DeepTag/NeuralDeformableModels) use, and the same convention as their
    ``metrics/chamfer.py`` (DeepSDF's ``compute_trimesh_chamfer``). Our ``chamfer_mm`` is the mean of the
    two directions' mean unsquared distances instead.

    Args:
        a: ``(P, 3)`` points, mm.
        b: ``(Q, 3)`` points, mm.
    """
    dab, dba = nearest_distances(np.asarray(a, dtype=float), np.asarray(b, dtype=float))
    return float(np.mean(dab ** 2) + np.mean(dba ** 2))


def chamfer_floor_mm(vertices: np.ndarray, faces: np.ndarray, n_points: int, seed: int) -> float:
    """The Chamfer distance a perfect reconstruction scores (mm): a mesh's ``n_points`` samples drawn with
    ``seed`` against an independent sampling with ``seed + 1`` (the pair ``mesh_metrics`` draws).

    For a surface of area ``A`` it is close to ``0.5 sqrt(A / n_points)``, the mean nearest-neighbour
    distance of a planar Poisson process of density ``n_points / A``: about 1.1 mm at ED and 0.9 mm at ES for
    3,000 points on the heart's surfaces.
    """
    return chamfer_mm(sample_surface(vertices, faces, n_points, seed)[0],
                      sample_surface(vertices, faces, n_points, seed + 1)[0])


def surface_distance_mm(a_vertices: np.ndarray, a_faces: np.ndarray, b_vertices: np.ndarray, b_faces: np.ndarray,
                        n_points: int = DENSE_POINTS, seed: int = 0) -> tuple[float, float]:
    """Two-sided surface-to-surface distance (mm): mean and 95th percentile, from dense samples.

    ``n_points`` area-uniform samples of each mesh are measured against the OTHER mesh's triangles with
    the exact point-to-triangle distance (``point_to_mesh_mm``); the ``2 n_points`` distances are pooled.
    Unlike the Chamfer distance between two point samplings, it has no sampling floor: a mesh against
    itself gives 0 (up to rounding), and its Monte Carlo error shrinks as ``1/sqrt(n_points)``.

    Returns:
        ``(mean, p95)`` in mm (``numpy.percentile`` with linear interpolation).
    """
    a_pts, _ = sample_surface(a_vertices, a_faces, n_points, seed)
    b_pts, _ = sample_surface(b_vertices, b_faces, n_points, seed + 1)
    d = np.concatenate([point_to_mesh_mm(a_pts, b_vertices, b_faces), point_to_mesh_mm(b_pts, a_vertices, a_faces)])
    return float(d.mean()), float(np.percentile(d, 95))


def normal_consistency(a_pts: np.ndarray, a_nrm: np.ndarray, b_pts: np.ndarray, b_nrm: np.ndarray) -> float:
    """Mean absolute cosine between each sample's normal and its nearest neighbour's normal, both ways.

    ``NC = (mean_i |n_a(i) . n_b(nn_b(i))| + mean_j |n_b(j) . n_a(nn_a(j))|) / 2``; 1 for identical
    surfaces, insensitive to the orientation (winding) of either mesh.

    Args:
        a_pts: ``(P, 3)`` points, mm; a_nrm: ``(P, 3)`` unit normals.
        b_pts: ``(Q, 3)`` points, mm; b_nrm: ``(Q, 3)`` unit normals.
    """
    a_nrm = np.asarray(a_nrm, dtype=float)
    b_nrm = np.asarray(b_nrm, dtype=float)
    ia = cKDTree(b_pts).query(a_pts)[1]
    ib = cKDTree(a_pts).query(b_pts)[1]
    cos_ab = np.abs(np.einsum("ij,ij->i", a_nrm, b_nrm[ia]))
    cos_ba = np.abs(np.einsum("ij,ij->i", b_nrm, a_nrm[ib]))
    return float(0.5 * (cos_ab.mean() + cos_ba.mean()))


def p2f_mm(pred_points: np.ndarray, gt_vertices: np.ndarray, gt_faces: np.ndarray) -> float:
    """Point-to-face distance (mm): mean exact distance from predicted samples to the GT triangles.

    Args:
        pred_points: ``(n, 3)`` samples of the predicted surface, mm.
        gt_vertices: ``(V, 3)`` ground-truth vertices, mm.
        gt_faces: ``(F, 3)`` ground-truth faces.
    """
    return float(point_to_mesh_mm(pred_points, gt_vertices, gt_faces).mean())


def enf(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Fraction of faces with at least one edge-adjacent face whose normal points against their own.

    Faces ``f, g`` are edge-adjacent when they share an (undirected) edge; ``f`` is flagged when
    ``n_f . n_g < 0`` for some such ``g`` (threshold delta = 0; normals from the winding). Every pair of
    faces on a non-manifold edge counts as adjacent. Result in ``[0, 1]``; 0 for a consistently oriented
    mesh without fold-overs.

    Args:
        vertices: ``(V, 3)`` mm.
        faces: ``(F, 3)`` vertex indices.
    """
    faces = np.asarray(faces, dtype=np.int64)
    normals = face_normals(np.asarray(vertices, dtype=float)[faces])
    f, g = edge_face_pairs(faces).T
    against = np.einsum("ij,ij->i", normals[f], normals[g]) < 0
    flagged = np.zeros(len(faces), dtype=bool)
    flagged[f[against]] = True
    flagged[g[against]] = True
    return float(flagged.mean())


def distance_metrics(pred: pv.PolyData, gt: pv.PolyData, n_points: int = 3000, seed: int = 0) -> dict[str, float]:
    """The distances of ``mesh_metrics`` that need no assignment: ``cd_mm``, ``p2f_mm``, ``hd95_mm`` (mm).

    Same samples as ``mesh_metrics`` (``pred`` with ``seed``, ``gt`` with ``seed + 1``), so the values are
    identical to its; for studies that reconstruct many variants (the robustness study) and skip the EMD.
    """
    pv_, pf = triangles(pred)
    gv, gf = triangles(gt)
    a_pts, _ = sample_surface(pv_, pf, n_points, seed)
    b_pts, _ = sample_surface(gv, gf, n_points, seed + 1)
    return {"cd_mm": chamfer_mm(a_pts, b_pts), "p2f_mm": p2f_mm(a_pts, gv, gf), "hd95_mm": hd95_mm(a_pts, b_pts)}


def mesh_metrics(pred: pv.PolyData, gt: pv.PolyData, n_points: int = 3000, seed: int = 0) -> dict[str, float]:
    """All metrics of ``pred`` against ``gt`` (both in mm).

    ``n_points`` samples are drawn uniformly by area on each mesh, independently: ``pred`` with ``seed``,
    ``gt`` with ``seed + 1`` (``sample_surface``). Distances use the samples, except ``p2f_mm`` (pred
    samples to the exact GT triangles) and the dense two-sided surface distance; ``enf`` and ``si``
    describe ``pred`` alone. ``cd_floor_mm`` is the Chamfer distance of the GT's samples against a
    second, independent sampling of the GT at the same count (the GT samples with ``seed``): what a
    perfect reconstruction scores, so ``mesh_metrics(gt, gt)`` gives ``cd_mm == cd_floor_mm`` exactly.

    Returns:
        ``{"cd_mm", "emd_mm", "p2f_mm", "nc", "enf", "si", "hd95_mm", "cd_floor_mm", "s2s_mean_mm",
        "s2s_p95_mm", "cd_paper_mm2"}`` as floats (distances in mm, ``cd_paper_mm2`` in mm^2).
    """
    pv_, pf = triangles(pred)
    gv, gf = triangles(gt)
    a_pts, a_nrm = sample_surface(pv_, pf, n_points, seed)
    b_pts, b_nrm = sample_surface(gv, gf, n_points, seed + 1)
    s2s_mean, s2s_p95 = surface_distance_mm(pv_, pf, gv, gf, DENSE_POINTS, seed + 2)
    return {
        "cd_mm": chamfer_mm(a_pts, b_pts),
        "emd_mm": emd_mm(a_pts, b_pts),
        "p2f_mm": p2f_mm(a_pts, gv, gf),
        "nc": normal_consistency(a_pts, a_nrm, b_pts, b_nrm),
        "enf": enf(pv_, pf),
        "si": self_intersection(pv_, pf),
        "hd95_mm": hd95_mm(a_pts, b_pts),
        "cd_floor_mm": chamfer_floor_mm(gv, gf, n_points, seed),
        "s2s_mean_mm": s2s_mean,
        "s2s_p95_mm": s2s_p95,
        "cd_paper_mm2": chamfer_paper_mm2(a_pts, b_pts),
    }
