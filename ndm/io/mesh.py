"""Triangle meshes on disk through pyvista/VTK (``.vtp``, ``.vtk``, ``.ply``, ``.stl``, ``.obj``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyvista as pv

from ndm.errors import InputError
from ndm.io.atomic import atomic_path


def to_polydata(vertices: np.ndarray, faces: np.ndarray) -> pv.PolyData:
    """``(V, 3)`` vertices (mm) and ``(F, 3)`` vertex indices -> ``pv.PolyData``."""
    faces = np.asarray(faces, dtype=np.int64)
    cells = np.hstack([np.full((len(faces), 1), 3, dtype=np.int64), faces]).ravel()
    return pv.PolyData(np.asarray(vertices, dtype=float), cells)


def triangles(mesh: pv.PolyData) -> tuple[np.ndarray, np.ndarray]:
    """``(V, 3)`` float vertices and ``(F, 3)`` int faces of a triangulated copy of ``mesh``."""
    tri = mesh if mesh.is_all_triangles else mesh.triangulate()
    return np.asarray(tri.points, dtype=float), np.asarray(tri.faces, dtype=np.int64).reshape(-1, 4)[:, 1:]


def save_mesh(path: str | Path, mesh: pv.PolyData) -> None:
    """Write ``mesh`` atomically; the format follows the suffix."""
    with atomic_path(path) as tmp:
        mesh.save(str(tmp))


def load_mesh(path: str | Path) -> pv.PolyData:
    """Read a surface mesh; raises ``InputError`` when missing or empty."""
    path = Path(path)
    if not path.exists():
        raise InputError(path, "mesh file not found", "run the stage that writes it first")
    try:
        mesh = pv.read(str(path))
    except Exception as err:  # VTK readers raise many types
        raise InputError(path, f"not a readable mesh ({err})", "give a .vtp, .vtk, .ply, .stl or .obj file") from None
    if not isinstance(mesh, pv.PolyData):
        mesh = mesh.extract_surface()
    if mesh.n_points == 0 or mesh.n_cells == 0:
        raise InputError(path, "mesh is empty", "check the stage that wrote it")
    return mesh
