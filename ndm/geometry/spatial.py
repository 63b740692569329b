"""Nearest-neighbour queries on point sets (``scipy.spatial.cKDTree``), shared by distances and intersections.

Point sets are ``(N, 3)`` float arrays in millimetres.
"""

from __future__ import annotations

from itertools import chain

import numpy as np
from scipy.spatial import cKDTree


def nearest_distances(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Nearest-neighbour distances (mm) ``a -> b`` ``(P,)`` and ``b -> a`` ``(Q,)``."""
    return cKDTree(b).query(a)[0], cKDTree(a).query(b)[0]


def point_normals(points: np.ndarray, k: int = 12) -> np.ndarray:
    """``(N, 3)`` unit normals of a dense sample of a surface, ``points`` ``(N, 3)``: the direction of least
    spread (smallest eigenvector of the covariance) of each point's ``k`` nearest neighbours, itself included.
    Unoriented (the sign is arbitrary). Needs ``N >= k >= 3``."""
    points = np.asarray(points, dtype=float)
    if not 3 <= k <= len(points):
        raise ValueError(f"point_normals: need 3 <= k <= N points, got k={k}, N={len(points)}")
    neighbours = points[cKDTree(points).query(points, k=k)[1]]  # (N, k, 3)
    centred = neighbours - neighbours.mean(1, keepdims=True)
    return np.linalg.eigh(np.einsum("nki,nkj->nij", centred, centred))[1][:, :, 0]


def ball_pairs(tree: cKDTree, queries: np.ndarray, radius: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(i, j)`` index arrays: every tree point ``j`` within ``radius[i]`` of ``queries[i]``, grouped by ``i``."""
    hits = tree.query_ball_point(queries, r=radius, return_sorted=False)
    counts = np.fromiter(map(len, hits), dtype=np.int64, count=len(hits))
    j = np.fromiter(chain.from_iterable(hits), dtype=np.int64, count=int(counts.sum()))
    return np.repeat(np.arange(len(queries)), counts), j


def facing_pairs(vertices: np.ndarray, faces: np.ndarray, radius: float, max_cos: float = -0.5) -> np.ndarray:
    """``(P, 2)`` vertex pairs ``(i, j)``, ``i < j``, of one mesh that lie within ``radius`` of each other on two
    sheets facing each other: their area-weighted vertex normals meet at a cosine below ``max_cos``.

    Neighbours on one smooth sheet have nearly parallel normals and are excluded; what is left are the places where
    the surface nearly touches itself (a crescent's thin tips, the two walls of a slit). ``vertices`` (V, 3),
    ``faces`` (F, 3); ``radius`` in the vertices' units."""
    vertices, faces = np.asarray(vertices, dtype=float), np.asarray(faces)
    corners = vertices[faces]
    area_normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    normals = np.zeros_like(vertices)
    for corner in range(3):
        np.add.at(normals, faces[:, corner], area_normals)
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
    pairs = cKDTree(vertices).query_pairs(radius, output_type="ndarray")
    if len(pairs) == 0:
        return np.zeros((0, 2), dtype=np.int64)
    facing = np.einsum("ij,ij->i", normals[pairs[:, 0]], normals[pairs[:, 1]]) < max_cos
    return pairs[facing].astype(np.int64)
