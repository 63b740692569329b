"""Global alignment of labelled surfaces to labelled points: iterative closest points with one rigid, similarity or
affine map shared by every surface.

The NDM's forward pass predicts the heart's pose and size from the encoder's code; its remaining global error (a few
per cent of scale and a few degrees, the same on all three surfaces) is removed by aligning the output to the input
points it was predicted from: each point is matched to the nearest vertex of its own surface (a k-d tree per
surface), the map of the requested ``kind`` that best carries the matched vertices onto the points (least squares;
Umeyama's closed form for ``rigid`` and ``similarity``) is solved, and the two steps are repeated. One invertible map
for the whole heart keeps every mesh fold-free, the surfaces' nesting and the vertex correspondence.
"""

from __future__ import annotations

from typing import Mapping

import numpy as np
from scipy.spatial import cKDTree

#: The kinds of global map, from none to the most general.
ALIGNMENTS: tuple[str, ...] = ("none", "rigid", "similarity", "affine")

#: An affine map is kept only when its singular values lie within this factor of their geometric mean (no axis
#: stretched or squeezed by more than 25 % against the others); otherwise the similarity is used.
MAX_ANISOTROPY = 1.25


def check_alignment(kind: str) -> str:
    """``kind`` if it names an alignment of ``ALIGNMENTS``, else a ValueError naming the choices."""
    if kind not in ALIGNMENTS:
        raise ValueError(f"alignment must be one of {', '.join(ALIGNMENTS)}, not {kind!r}")
    return kind


def fit_transform(source: np.ndarray, target: np.ndarray, kind: str) -> tuple[np.ndarray, np.ndarray]:
    """The map ``x -> matrix @ x + offset`` of ``kind`` minimising ``sum_i |matrix @ source_i + offset - target_i|^2``.

    Args:
        source: ``(N, 3)`` points; target: ``(N, 3)`` their matches (N >= 4, not all on one line).
        kind: ``rigid`` (rotation), ``similarity`` (rotation times a scale) or ``affine`` (any matrix with a
            positive determinant and at most ``MAX_ANISOTROPY`` of anisotropy; else the similarity).

    Returns:
        ``matrix (3, 3)``, ``offset (3,)``.
    """
    if kind == "none":
        return np.eye(3), np.zeros(3)
    source_mean, target_mean = source.mean(0), target.mean(0)
    a, b = source - source_mean, target - target_mean
    matrix = None
    if kind == "affine":
        solution = np.linalg.lstsq(a, b, rcond=None)[0].T
        singular = np.linalg.svd(solution, compute_uv=False)
        if np.linalg.det(solution) > 0 and singular[0] <= MAX_ANISOTROPY ** 2 * singular[-1]:
            matrix = solution
    if matrix is None:
        u, s, vt = np.linalg.svd(b.T @ a)
        signs = np.array([1.0, 1.0, np.sign(np.linalg.det(u @ vt))])
        rotation = (u * signs) @ vt
        scale = (s * signs).sum() / (a ** 2).sum() if kind != "rigid" else 1.0
        matrix = scale * rotation
    return matrix, target_mean - matrix @ source_mean


def align_to_points(vertices: Mapping[str, np.ndarray], points: Mapping[str, np.ndarray], kind: str,
                    iterations: int = 15) -> tuple[np.ndarray, np.ndarray]:
    """The map of ``kind`` (``fit_transform``) carrying the surfaces onto their points, by closest-vertex ICP.

    Each round matches every point to the nearest vertex of its surface in the mesh's own frame (the point carried
    back by the inverse of the current map, one k-d tree per surface built once: the exact nearest vertex for a
    similarity, and for an affine map of at most ``MAX_ANISOTROPY`` its nearest in the slightly skewed metric),
    then solves the map from those matches.

    Args:
        vertices: surface -> ``(V, 3)`` mesh vertices; points: surface -> ``(P, 3)`` the points of that surface
            (same units; a surface without points is not matched).
        kind: one of ``ALIGNMENTS``; iterations: match-and-solve rounds (it stops early once a round moves no
            matched vertex by more than 1e-6 of the points' extent).

    Returns:
        ``matrix (3, 3)``, ``offset (3,)``: apply as ``vertices @ matrix.T + offset``.
    """
    check_alignment(kind)
    matrix, offset = np.eye(3), np.zeros(3)
    surfaces = [s for s in vertices if len(points.get(s, ())) > 0]
    if kind == "none" or not surfaces:
        return matrix, offset
    trees = {s: cKDTree(vertices[s]) for s in surfaces}
    targets = np.concatenate([points[s] for s in surfaces])
    tolerance = 1e-6 * float(np.ptp(targets, axis=0).max())
    for _ in range(iterations):
        inverse = np.linalg.inv(matrix)
        matched = np.concatenate([vertices[s][trees[s].query((points[s] - offset) @ inverse.T)[1]] for s in surfaces])
        new_matrix, new_offset = fit_transform(matched, targets, kind)
        moved = np.abs(matched @ (new_matrix - matrix).T + (new_offset - offset)).max()
        matrix, offset = new_matrix, new_offset
        if moved <= tolerance:
            break
    return matrix, offset
