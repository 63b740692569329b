"""Distances in millimetres: Chamfer and HD95 between point sets, exact point-to-triangle-mesh distance.

Point-to-triangle distances are exact (closest point on the nearest triangle, VTK's cell locator).
Point sets are ``(N, 3)`` float mm; meshes ``vertices (V, 3)`` mm and ``faces (F, 3)`` vertex indices.
"""

from __future__ import annotations

import numpy as np
import pyvista as pv

from ndm.geometry.spatial import nearest_distances


def chamfer_mm(a: np.ndarray, b: np.ndarray) -> float:
    """Symmetric Chamfer distance (mm): ``(mean_a min_b |a - b| + mean_b min_a |b - a|) / 2``.

    Args:
        a: ``(P, 3)`` points, mm.
        b: ``(Q, 3)`` points, mm.
    """
    dab, dba = nearest_distances(np.asarray(a, dtype=float), np.asarray(b, dtype=float))
    return float(0.5 * (dab.mean() + dba.mean()))


def hd95_mm(a: np.ndarray, b: np.ndarray) -> float:
    """95th percentile (mm) of the pooled nearest-neighbour distances of both directions.

    The ``P + Q`` distances ``a -> b`` and ``b -> a`` are pooled and ``numpy.percentile(., 95)`` (linear
    interpolation) is taken.

    Args:
        a: ``(P, 3)`` points, mm.
        b: ``(Q, 3)`` points, mm.
    """
    dab, dba = nearest_distances(np.asarray(a, dtype=float), np.asarray(b, dtype=float))
    return float(np.percentile(np.concatenate([dab, dba]), 95))


def point_to_mesh_mm(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Exact unsigned distance (mm) from each point to the nearest triangle of a mesh.

    VTK's static cell locator (``vtkStaticCellLocator.FindClosestPoint``, through pyvista's
    ``find_closest_cell(..., return_closest_point=True)``): a uniform bin broad phase, then the exact closest
    point on each candidate triangle (vertex, edge or interior). Three times faster than the vectorised
    Ericson region method it replaced and equal to it to 1e-14 mm on the default run's meshes.

    Args:
        points: ``(n, 3)`` mm.
        vertices: ``(V, 3)`` mm.
        faces: ``(F, 3)`` vertex indices.

    Returns:
        ``(n,)`` distances, mm.
    """
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if len(points) == 0:
        return np.zeros(0)
    mesh = pv.PolyData(np.asarray(vertices, dtype=float), np.column_stack([np.full(len(faces), 3), faces]).ravel())
    _, closest = mesh.find_closest_cell(points, return_closest_point=True)
    return np.linalg.norm(points - np.asarray(closest, dtype=float).reshape(-1, 3), axis=1)
