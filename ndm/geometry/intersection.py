"""Self-intersection of a triangle mesh: exact closed triangle-triangle tests behind a kd-tree broad phase.

Triangle-triangle intersection is exact up to floating point (Moller's interval test, with a 2-D
edge/containment test for coplanar pairs).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from ndm.geometry.sampling import face_normals
from ndm.geometry.spatial import ball_pairs

#: Relative tolerance below which a signed plane distance counts as zero in the triangle-triangle test.
PLANE_EPS = 1e-10
#: Candidate face pairs per vectorised block in ``self_intersection``.
_PAIR_BLOCK = 200_000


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
    n1 = face_normals(t1)
    n2 = face_normals(t2)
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


def _enclosing_spheres(tri: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The smallest sphere around each triangle of ``(F, 3, 3)``: centre ``(F, 3)`` and radius ``(F,)``.

    For an acute triangle it is the circumscribed sphere of its corners (centred in its plane); for a right, obtuse or
    degenerate one the sphere on its longest edge as diameter. A sliver's is up to a third smaller than the sphere
    about its centroid, which matters for the broad phase's ball queries.
    """
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    edges = np.stack([np.linalg.norm(c - b, axis=1), np.linalg.norm(a - c, axis=1), np.linalg.norm(b - a, axis=1)], 1)
    longest = edges.argmax(axis=1)  # the edge opposite corner 0, 1 or 2
    midpoints = np.stack([(b + c) / 2, (a + c) / 2, (a + b) / 2], axis=1)
    centre = midpoints[np.arange(len(tri)), longest]
    squared = edges ** 2
    normal = np.cross(b - a, c - a)
    n2 = np.einsum("ij,ij->i", normal, normal)
    acute = (2 * squared.max(axis=1) < squared.sum(axis=1)) & (n2 > 0)
    ab, ac = b[acute] - a[acute], c[acute] - a[acute]
    n = normal[acute]
    centre[acute] = a[acute] + (squared[acute, 1, None] * np.cross(n, ab) + squared[acute, 2, None] * np.cross(ac, n)) / (
        2 * n2[acute, None])
    return centre, np.linalg.norm(tri - centre[:, None], axis=2).max(axis=1)  # the corners' farthest, exact


def self_intersection(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Fraction of faces that intersect at least one non-adjacent face of the same mesh (see
    :func:`crossing_faces`), in ``[0, 1]``."""
    return float(crossing_faces(vertices, faces).mean())


def crossing_faces(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """``(F,)`` bool: the faces that intersect at least one non-adjacent face of the same mesh.

    Two faces are adjacent when they share a vertex; such pairs are never tested. Broad phase: a face
    ``f`` inside the sphere of centre ``c_f`` and radius ``R_f`` (its smallest enclosing sphere) can only touch ``g``
    when ``|c_f - c_g| <= R_f + R_g``; with ``R_g <= R_f`` that is within ``2 R_f``, so each face queries the
    centres within ``2 R_f`` (kd-tree ball query) and keeps the ones no larger than itself (each pair
    once, and one long face does not widen every other face's query), then the pairs are filtered by
    axis-aligned bounding-box overlap. Narrow phase: the exact closed
    triangle-triangle test of ``_triangles_intersect``.

    Args:
        vertices: ``(V, 3)`` mm.
        faces: ``(F, 3)`` vertex indices.

    Returns:
        ``(F,)`` bool, True for every face in at least one intersecting pair.
    """
    faces = np.asarray(faces, dtype=np.int64)
    tri = np.asarray(vertices, dtype=float)[faces]
    centre, radius = _enclosing_spheres(tri)
    eps = 1e-9 * (1.0 + np.ptp(tri.reshape(-1, 3), axis=0).max())
    i, j = ball_pairs(cKDTree(centre), centre, 2.0 * radius + eps)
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
    return flagged
