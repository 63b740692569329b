"""Surface-mesh metrics in millimetres: Chamfer, EMD, point-to-face, normal consistency, HD95, ENF, SI.

Every distance is Euclidean, in the units of the input coordinates (world millimetres everywhere in
NDM). Exact definitions, with formulae, are in ``docs/metrics.md``. Conventions used throughout:

- meshes are given as ``vertices (V, 3)`` float mm and ``faces (F, 3)`` int vertex indices;
- point sets are ``(N, 3)`` float mm arrays; normals are ``(N, 3)`` unit vectors;
- nearest neighbours come from ``scipy.spatial.cKDTree``; the optimal assignment from
  ``scipy.optimize.linear_sum_assignment``;
- point-to-triangle distances are exact (closest point on the triangle, Ericson's Voronoi-region method);
- triangle-triangle intersection is exact up to floating point (Moller's interval test, with a 2-D
  edge/containment test for coplanar pairs).
"""

from __future__ import annotations

from itertools import chain

import numpy as np
import pyvista as pv
from scipy.optimize import linear_sum_assignment
from scipy.spatial import cKDTree
from scipy.spatial.distance import cdist

from ndm.io.mesh import triangles

#: Points per block in the approximate EMD (each block is solved exactly).
EMD_CHUNK = 1000
#: Refinement passes of the approximate EMD.
EMD_PASSES = 6
#: Relative tolerance below which a signed plane distance counts as zero in the triangle-triangle test.
PLANE_EPS = 1e-10
#: Query points per vectorised block in ``point_to_mesh_mm``.
_POINT_BLOCK = 2048
#: Candidate face pairs per vectorised block in ``self_intersection``.
_PAIR_BLOCK = 200_000


# ----------------------------------------------------------------------------------------------------
# sampling
# ----------------------------------------------------------------------------------------------------
def _face_normals(tri: np.ndarray) -> np.ndarray:
    """``(F, 3, 3)`` triangle corners -> ``(F, 3)`` un-normalised normals (length = 2 x area, mm^2)."""
    return np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])


def sample_surface(vertices: np.ndarray, faces: np.ndarray, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """``n`` points uniform by area on a triangle mesh, and the unit normal of the face each lies on.

    A face is drawn with probability proportional to its area, then a point uniform inside it with the
    square-root trick: ``p = (1 - sqrt(r1)) a + sqrt(r1) (1 - r2) b + sqrt(r1) r2 c``, ``r1, r2 ~ U[0, 1)``.
    Zero-area faces are never drawn. ``numpy.random.default_rng(seed)`` makes the draw reproducible.

    Args:
        vertices: ``(V, 3)`` mm.
        faces: ``(F, 3)`` vertex indices.
        n: number of samples.
        seed: seed of the numpy ``Generator``.

    Returns:
        ``(n, 3)`` points (mm) and ``(n, 3)`` unit face normals (orientation follows the face winding).
    """
    tri = np.asarray(vertices, dtype=float)[np.asarray(faces, dtype=np.int64)]
    normals = _face_normals(tri)
    area = 0.5 * np.linalg.norm(normals, axis=1)
    if area.sum() <= 0:
        raise ValueError("cannot sample a mesh of zero area")
    rng = np.random.default_rng(seed)
    face = rng.choice(len(tri), size=n, p=area / area.sum())
    r1, r2 = rng.random((2, n, 1))
    s = np.sqrt(r1)
    t = tri[face]
    points = (1.0 - s) * t[:, 0] + s * (1.0 - r2) * t[:, 1] + s * r2 * t[:, 2]
    return points, normals[face] / (2.0 * area[face, None])


# ----------------------------------------------------------------------------------------------------
# point-set distances
# ----------------------------------------------------------------------------------------------------
def _nn_distances(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Nearest-neighbour distances (mm) ``a -> b`` ``(P,)`` and ``b -> a`` ``(Q,)``."""
    return cKDTree(b).query(a)[0], cKDTree(a).query(b)[0]


def chamfer_mm(a: np.ndarray, b: np.ndarray) -> float:
    """Symmetric Chamfer distance (mm): ``(mean_a min_b |a - b| + mean_b min_a |b - a|) / 2``.

    Args:
        a: ``(P, 3)`` points, mm.
        b: ``(Q, 3)`` points, mm.
    """
    dab, dba = _nn_distances(np.asarray(a, dtype=float), np.asarray(b, dtype=float))
    return float(0.5 * (dab.mean() + dba.mean()))


def hd95_mm(a: np.ndarray, b: np.ndarray) -> float:
    """95th percentile (mm) of the pooled nearest-neighbour distances of both directions.

    The ``P + Q`` distances ``a -> b`` and ``b -> a`` are pooled and ``numpy.percentile(., 95)`` (linear
    interpolation) is taken.

    Args:
        a: ``(P, 3)`` points, mm.
        b: ``(Q, 3)`` points, mm.
    """
    dab, dba = _nn_distances(np.asarray(a, dtype=float), np.asarray(b, dtype=float))
    return float(np.percentile(np.concatenate([dab, dba]), 95))


def _match_blocks(a: np.ndarray, b: np.ndarray, blocks_a: list[np.ndarray], blocks_b: list[np.ndarray],
                  sigma: np.ndarray) -> None:
    """Set ``sigma[blocks_a[k]]`` to the optimal assignment of ``a[blocks_a[k]]`` to ``b[blocks_b[k]]``."""
    for ia, ib in zip(blocks_a, blocks_b):
        rows, cols = linear_sum_assignment(cdist(a[ia], b[ib]))
        sigma[ia[rows]] = ib[cols]


def emd_mm(a: np.ndarray, b: np.ndarray, approximate: bool = False) -> float:
    """Earth mover's distance (mm): mean matched distance of the optimal one-to-one assignment.

    ``EMD = min_sigma (1/n) sum_i |a_i - b_sigma(i)|`` over permutations ``sigma``, solved exactly with
    ``linear_sum_assignment`` on the ``(n, n)`` Euclidean cost matrix (O(n^3) time, ``8 n^2`` bytes).

    ``approximate=True`` (for ``n`` beyond ~10,000, where the full matrix is the limit) never builds more
    than an ``EMD_CHUNK x EMD_CHUNK`` matrix: both sets are sorted along the principal axis of their union
    and cut into equal-count slabs matched exactly slab to slab; then ``EMD_PASSES`` refinement passes
    sort the matched pairs by their midpoints along one of the three principal axes (cycling, with the
    block boundaries shifted by half a chunk every other pass) and re-solve each block of pairs exactly.
    A re-solve never increases the cost, and the result is the cost of a valid one-to-one assignment,
    so it is an upper bound of the exact EMD (measured on two independent samplings of a sphere:
    +0.1 % at n = 3,000-4,000, +3 % at n = 10,000 in 5.6 s against 19 s exact).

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
    sigma = np.empty(n, dtype=np.int64)
    if not approximate or n <= EMD_CHUNK:
        _match_blocks(a, b, [np.arange(n)], [np.arange(n)], sigma)
        return float(np.linalg.norm(a - b[sigma], axis=1).mean())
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


# ----------------------------------------------------------------------------------------------------
# point-to-mesh distance
# ----------------------------------------------------------------------------------------------------
def _rowdot(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Row-wise dot products of ``(M, 3)`` arrays -> ``(M,)``."""
    return np.einsum("ij,ij->i", u, v)


def _closest_on_triangles(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Closest points ``(M, 3)`` on triangles ``(a, b, c)`` (each ``(M, 3)``) to points ``p`` ``(M, 3)``.

    Ericson, *Real-Time Collision Detection* (2005), section 5.1.5: the Voronoi region of ``p`` (a vertex,
    an edge or the interior) is found from six dot products; the first matching region wins, in
    Ericson's order. Degenerate (zero-area) triangles give NaN, which callers ignore.
    """
    ab, ac = b - a, c - a
    ap, bp, cp = p - a, p - b, p - c
    d1, d2 = _rowdot(ab, ap), _rowdot(ac, ap)
    d3, d4 = _rowdot(ab, bp), _rowdot(ac, bp)
    d5, d6 = _rowdot(ab, cp), _rowdot(ac, cp)
    vc = d1 * d4 - d3 * d2
    vb = d5 * d2 - d1 * d6
    va = d3 * d6 - d5 * d4
    with np.errstate(divide="ignore", invalid="ignore"):
        v_ab = (d1 / (d1 - d3))[:, None]
        w_ac = (d2 / (d2 - d6))[:, None]
        w_bc = ((d4 - d3) / ((d4 - d3) + (d5 - d6)))[:, None]
        denom = va + vb + vc
        v_in, w_in = (vb / denom)[:, None], (vc / denom)[:, None]
    regions = [
        (d1 <= 0) & (d2 <= 0),                              # vertex a
        (d3 >= 0) & (d4 <= d3),                             # vertex b
        (vc <= 0) & (d1 >= 0) & (d3 <= 0),                  # edge ab
        (d6 >= 0) & (d5 <= d6),                             # vertex c
        (vb <= 0) & (d2 >= 0) & (d6 <= 0),                  # edge ac
        (va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0),        # edge bc
    ]
    points = [a, b, a + v_ab * ab, c, a + w_ac * ac, b + w_bc * (c - b)]
    return np.select([r[:, None] for r in regions], points, default=a + v_in * ab + w_in * ac)


def _neighbour_pairs(tree: cKDTree, queries: np.ndarray, radius: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(i, j)`` index arrays: every tree point ``j`` within ``radius[i]`` of ``queries[i]``, grouped by ``i``."""
    hits = tree.query_ball_point(queries, r=radius, return_sorted=False)
    counts = np.fromiter((len(h) for h in hits), dtype=np.int64, count=len(hits))
    j = np.fromiter(chain.from_iterable(hits), dtype=np.int64, count=int(counts.sum()))
    return np.repeat(np.arange(len(queries)), counts), j


def point_to_mesh_mm(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Exact unsigned distance (mm) from each point to the nearest triangle of a mesh.

    Broad phase: the nearest mesh vertex (kd-tree) bounds the answer by ``d_v``; a triangle with centroid
    ``c`` and circumscribing radius ``R`` (max centroid-to-corner distance) can only be closer if
    ``|p - c| <= d_v + R``, so candidates are the centroids within ``d_v + max R`` (kd-tree ball query).
    Narrow phase: the closest point on every candidate triangle (Ericson's region method, vectorised);
    the distance is the minimum over the candidates and the nearest vertex (zero-area faces are thus
    represented by their corners and their neighbours). One very long face widens every query (``max R``).

    Args:
        points: ``(n, 3)`` mm.
        vertices: ``(V, 3)`` mm.
        faces: ``(F, 3)`` vertex indices.

    Returns:
        ``(n,)`` distances, mm.
    """
    points = np.asarray(points, dtype=float)
    vertices = np.asarray(vertices, dtype=float)
    faces = np.asarray(faces, dtype=np.int64)
    tri = vertices[faces]
    centroid = tri.mean(axis=1)
    reach = np.linalg.norm(tri - centroid[:, None], axis=2).max()
    eps = 1e-9 * (1.0 + np.ptp(vertices, axis=0).max())
    d_vertex = cKDTree(vertices[np.unique(faces)]).query(points)[0]
    centroids = cKDTree(centroid)
    out = np.empty(len(points))
    for start in range(0, len(points), _POINT_BLOCK):
        p = points[start:start + _POINT_BLOCK]
        dv = d_vertex[start:start + _POINT_BLOCK]
        i, j = _neighbour_pairs(centroids, p, dv + reach + eps)
        t = tri[j]
        d = np.linalg.norm(p[i] - _closest_on_triangles(p[i], t[:, 0], t[:, 1], t[:, 2]), axis=1)
        best = dv.copy()
        np.fmin.at(best, i, d)
        out[start:start + _POINT_BLOCK] = best
    return out


def p2f_mm(pred_points: np.ndarray, gt_vertices: np.ndarray, gt_faces: np.ndarray) -> float:
    """Point-to-face distance (mm): mean exact distance from predicted samples to the GT triangles.

    Args:
        pred_points: ``(n, 3)`` samples of the predicted surface, mm.
        gt_vertices: ``(V, 3)`` ground-truth vertices, mm.
        gt_faces: ``(F, 3)`` ground-truth faces.
    """
    return float(point_to_mesh_mm(pred_points, gt_vertices, gt_faces).mean())


# ----------------------------------------------------------------------------------------------------
# mesh quality: ENF and self-intersection
# ----------------------------------------------------------------------------------------------------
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
    normals = _face_normals(np.asarray(vertices, dtype=float)[faces])
    edges = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    owner = np.repeat(np.arange(len(faces)), 3)
    order = np.lexsort((edges[:, 1], edges[:, 0]))
    edges, owner = edges[order], owner[order]
    flagged = np.zeros(len(faces), dtype=bool)
    offset = 1
    while offset < len(edges):
        same = np.all(edges[offset:] == edges[:-offset], axis=1)
        if not same.any():
            break
        f, g = owner[:-offset][same], owner[offset:][same]
        against = np.einsum("ij,ij->i", normals[f], normals[g]) < 0
        flagged[f[against]] = True
        flagged[g[against]] = True
        offset += 1
    return float(flagged.mean())


def _orient2d(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Twice the signed area of 2-D triangles ``(a, b, c)``, each ``(M, 2)`` -> ``(M,)``."""
    return (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])


def _coplanar_overlap(t1: np.ndarray, t2: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """Closed overlap of coplanar triangle pairs ``(M, 3, 3)``, projected along their normal's largest axis."""
    drop = np.argmax(np.abs(normal), axis=1)
    keep = np.stack([(drop + 1) % 3, (drop + 2) % 3], axis=1)
    p = np.take_along_axis(t1, keep[:, None, :], axis=2)
    q = np.take_along_axis(t2, keep[:, None, :], axis=2)
    hit = np.zeros(len(t1), dtype=bool)
    for i in range(3):
        p0, p1 = p[:, i], p[:, (i + 1) % 3]
        for j in range(3):
            q0, q1 = q[:, j], q[:, (j + 1) % 3]
            boxes = np.all(np.minimum(p0, p1) <= np.maximum(q0, q1), axis=1) & np.all(
                np.minimum(q0, q1) <= np.maximum(p0, p1), axis=1
            )
            hit |= (
                boxes
                & (_orient2d(p0, p1, q0) * _orient2d(p0, p1, q1) <= 0)
                & (_orient2d(q0, q1, p0) * _orient2d(q0, q1, p1) <= 0)
            )

    def inside(pt: np.ndarray, tri: np.ndarray) -> np.ndarray:
        o = np.stack([_orient2d(tri[:, k], tri[:, (k + 1) % 3], pt) for k in range(3)], axis=1)
        return np.all(o >= 0, axis=1) | np.all(o <= 0, axis=1)

    return hit | inside(p[:, 0], q) | inside(q[:, 0], p)


def _plane_interval(tri: np.ndarray, dist: np.ndarray, direction: np.ndarray, origin: np.ndarray) -> np.ndarray:
    """``(M, 2)`` parameter interval along ``direction`` of the segment where triangles meet the other plane.

    The segment's ends are the corners with ``dist == 0`` and the edge points where ``dist`` changes sign,
    all of which lie on the planes' common line.
    """
    t = np.einsum("mij,mj->mi", tri - origin[:, None], direction)
    candidates = [np.where(dist == 0, t, np.nan)]
    for i, j in ((0, 1), (1, 2), (2, 0)):
        crossing = dist[:, i] * dist[:, j] < 0
        with np.errstate(divide="ignore", invalid="ignore"):
            at = t[:, i] + (t[:, j] - t[:, i]) * dist[:, i] / (dist[:, i] - dist[:, j])
        candidates.append(np.where(crossing, at, np.nan)[:, None])
    stacked = np.hstack(candidates)
    return np.stack([np.nanmin(stacked, axis=1), np.nanmax(stacked, axis=1)], axis=1)


def _triangles_intersect(t1: np.ndarray, t2: np.ndarray) -> np.ndarray:
    """Whether closed triangles ``t1[m]`` and ``t2[m]`` (``(M, 3, 3)`` each) intersect -> ``(M,)`` bool.

    Moller (1997), "A fast triangle-triangle intersection test": reject when all corners of one triangle
    lie strictly on one side of the other's plane; otherwise both triangles cut the planes' common line
    in an interval and they intersect iff the intervals overlap. Coplanar pairs use a 2-D test (edge-edge
    crossings, or one triangle containing a corner of the other). Signed distances below
    ``PLANE_EPS`` times the pair's size are snapped to zero, so touching counts as intersecting.
    """
    n1 = _face_normals(t1)
    n2 = _face_normals(t2)
    size = np.maximum(np.ptp(t1, axis=1).max(axis=1), np.ptp(t2, axis=1).max(axis=1))
    d1 = np.einsum("mij,mj->mi", t1 - t2[:, None, 0], n2)  # corners of t1 vs plane of t2 (x |n2|)
    d2 = np.einsum("mij,mj->mi", t2 - t1[:, None, 0], n1)
    d1[np.abs(d1) <= PLANE_EPS * size[:, None] * np.linalg.norm(n2, axis=1)[:, None]] = 0.0
    d2[np.abs(d2) <= PLANE_EPS * size[:, None] * np.linalg.norm(n1, axis=1)[:, None]] = 0.0
    separated = np.zeros(len(t1), dtype=bool)
    for d in (d1, d2):
        separated |= np.all(d > 0, axis=1) | np.all(d < 0, axis=1)
    coplanar = ~separated & (np.all(d1 == 0, axis=1) | np.all(d2 == 0, axis=1))
    general = ~separated & ~coplanar
    hit = np.zeros(len(t1), dtype=bool)
    larger = np.where((np.linalg.norm(n2, axis=1) >= np.linalg.norm(n1, axis=1))[:, None], n2, n1)
    hit[coplanar] = _coplanar_overlap(t1[coplanar], t2[coplanar], larger[coplanar])
    g1, g2 = t1[general], t2[general]
    direction = np.cross(n1[general], n2[general])
    origin = g1[:, 0]
    i1 = _plane_interval(g1, d1[general], direction, origin)
    i2 = _plane_interval(g2, d2[general], direction, origin)
    hit[general] = np.maximum(i1[:, 0], i2[:, 0]) <= np.minimum(i1[:, 1], i2[:, 1])
    return hit


def self_intersection(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Fraction of faces that intersect at least one non-adjacent face of the same mesh.

    Two faces are adjacent when they share a vertex; such pairs are never tested. Broad phase: a face
    ``f`` with centroid ``c_f`` and circumscribing radius ``R_f`` can only touch ``g`` when
    ``|c_f - c_g| <= R_f + R_g``; with ``R_g <= R_f`` that is within ``2 R_f``, so each face queries the
    centroids within ``2 R_f`` (kd-tree ball query) and keeps the ones no larger than itself (each pair
    once, and one long face does not widen every other face's query), then the pairs are filtered by
    axis-aligned bounding-box overlap. Narrow phase: the exact closed
    triangle-triangle test of ``_triangles_intersect``.

    Args:
        vertices: ``(V, 3)`` mm.
        faces: ``(F, 3)`` vertex indices.

    Returns:
        ``(number of faces in at least one intersecting pair) / F``, in ``[0, 1]``.
    """
    faces = np.asarray(faces, dtype=np.int64)
    tri = np.asarray(vertices, dtype=float)[faces]
    centroid = tri.mean(axis=1)
    radius = np.linalg.norm(tri - centroid[:, None], axis=2).max(axis=1)
    eps = 1e-9 * (1.0 + np.ptp(tri.reshape(-1, 3), axis=0).max())
    i, j = _neighbour_pairs(cKDTree(centroid), centroid, 2.0 * radius + eps)
    keep = (radius[j] < radius[i]) | ((radius[j] == radius[i]) & (j > i))
    i, j = i[keep], j[keep]
    lo, hi = tri.min(axis=1), tri.max(axis=1)
    boxes = np.all(lo[i] <= hi[j] + eps, axis=1) & np.all(lo[j] <= hi[i] + eps, axis=1)
    i, j = i[boxes], j[boxes]
    apart = ~np.any(faces[i][:, :, None] == faces[j][:, None, :], axis=(1, 2))
    i, j = i[apart], j[apart]
    flagged = np.zeros(len(faces), dtype=bool)
    for start in range(0, len(i), _PAIR_BLOCK):
        bi, bj = i[start:start + _PAIR_BLOCK], j[start:start + _PAIR_BLOCK]
        hit = _triangles_intersect(tri[bi], tri[bj])
        flagged[bi[hit]] = True
        flagged[bj[hit]] = True
    return float(flagged.mean())


# ----------------------------------------------------------------------------------------------------
# all metrics of one predicted mesh against its ground truth
# ----------------------------------------------------------------------------------------------------
def mesh_metrics(pred: pv.PolyData, gt: pv.PolyData, n_points: int = 3000, seed: int = 0) -> dict[str, float]:
    """All metrics of ``pred`` against ``gt`` (both in mm).

    ``n_points`` samples are drawn uniformly by area on each mesh with the same ``seed``
    (``sample_surface``). Distances use the samples, except ``p2f_mm`` (pred samples to the exact GT
    triangles); ``enf`` and ``si`` describe ``pred`` alone.

    Returns:
        ``{"cd_mm", "emd_mm", "p2f_mm", "nc", "enf", "si", "hd95_mm"}`` as floats (distances in mm).
    """
    pv_, pf = triangles(pred)
    gv, gf = triangles(gt)
    a_pts, a_nrm = sample_surface(pv_, pf, n_points, seed)
    b_pts, b_nrm = sample_surface(gv, gf, n_points, seed)
    return {
        "cd_mm": chamfer_mm(a_pts, b_pts),
        "emd_mm": emd_mm(a_pts, b_pts),
        "p2f_mm": p2f_mm(a_pts, gv, gf),
        "nc": normal_consistency(a_pts, a_nrm, b_pts, b_nrm),
        "enf": enf(pv_, pf),
        "si": self_intersection(pv_, pf),
        "hd95_mm": hd95_mm(a_pts, b_pts),
    }
