"""Area-uniform sampling of triangle meshes, their face normals, and farthest-point subsets of point sets.

Meshes are ``vertices (V, 3)`` float mm and ``faces (F, 3)`` int vertex indices.
"""

from __future__ import annotations

import fpsample
import numpy as np


def face_normals(tri: np.ndarray) -> np.ndarray:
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
    normals = face_normals(tri)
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


def farthest_point_indices(points: np.ndarray, n: int) -> np.ndarray:
    """Sorted indices of ``n`` farthest-point samples of ``(N, 3)`` points, starting at point 0 (deterministic);
    all N indices when ``N <= n``."""
    if len(points) <= n:
        return np.arange(len(points))
    return np.sort(fpsample.fps_sampling(np.asarray(points, dtype=np.float32), n, start_idx=0))
