"""The mesh file formats the writers offer (names only: no VTK import, so ``ndm --help`` stays fast).

Each format is a file suffix that pyvista hands to VTK's own writer: ``vtp`` (XML PolyData, the default and
the one every stage reads), ``vtk`` (legacy VTK), ``obj`` (Wavefront OBJ), ``stl`` (binary STL, a triangle
soup: a reader merges its corners, so the vertex order is not kept) and ``ply`` (binary PLY, float32).
"""

from __future__ import annotations

MESH_FORMATS: tuple[str, ...] = ("vtp", "vtk", "obj", "stl", "ply")
DEFAULT_MESH_FORMAT = "vtp"


def check_mesh_format(name: str, option: str) -> str:
    """``name`` when it is one of :data:`MESH_FORMATS`; else a one-line ``ValueError`` naming ``option``."""
    if name not in MESH_FORMATS:
        raise ValueError(f"{option} is '{name}'; use {', '.join(MESH_FORMATS[:-1])} or {MESH_FORMATS[-1]}")
    return name
