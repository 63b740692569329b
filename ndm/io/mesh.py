"""Triangle meshes on disk through pyvista/VTK (``.vtp``, ``.vtk``, ``.ply``, ``.stl``, ``.obj``)."""

from __future__ import annotations

import contextlib
import logging
import warnings
from pathlib import Path
from typing import Iterator

import numpy as np
import pyvista as pv
from vtkmodules.vtkCommonCore import vtkLogger
from vtkmodules.vtkIOXML import vtkXMLPolyDataWriter

from ndm.errors import InputError
from ndm.io.atomic import atomic_path
from ndm.io.formats import DEFAULT_MESH_FORMAT, check_mesh_format


def to_polydata(vertices: np.ndarray, faces: np.ndarray) -> pv.PolyData:
    """``(V, 3)`` vertices (mm) and ``(F, 3)`` vertex indices -> ``pv.PolyData``."""
    faces = np.asarray(faces, dtype=np.int64)
    cells = np.hstack([np.full((len(faces), 1), 3, dtype=np.int64), faces]).ravel()
    return pv.PolyData(np.asarray(vertices, dtype=float), cells)


def triangles(mesh: pv.PolyData) -> tuple[np.ndarray, np.ndarray]:
    """``(V, 3)`` float vertices and ``(F, 3)`` int faces of a triangulated copy of ``mesh``."""
    tri = mesh if mesh.is_all_triangles else mesh.triangulate()
    return np.asarray(tri.points, dtype=float), np.asarray(tri.faces, dtype=np.int64).reshape(-1, 4)[:, 1:]


def _write_vtp(path: Path, mesh: pv.PolyData) -> None:
    """VTK XML PolyData with its arrays appended as raw LZ4-compressed binary.

    pyvista's ``save`` writes them inline as base64 zlib blocks. On a 23,500-triangle ground-truth surface
    the appended raw LZ4 file is 16 % larger (593 against 511 kB) but writes in 2.9 against 30 ms and reads
    in 1.3 against 7.5 ms (``pv.read``); training reads 600 such surfaces in every stage job (acquisition
    augmentation). VTK 8 and later (ParaView 5.5 and later, pyvista) read it.
    """
    writer = vtkXMLPolyDataWriter()
    writer.SetFileName(str(path))
    writer.SetInputData(mesh)
    writer.SetDataModeToAppended()
    writer.EncodeAppendedDataOff()
    writer.SetCompressorTypeToLZ4()
    if writer.Write() != 1:
        raise OSError(f"VTK could not write {path}")


def save_mesh(path: str | Path, mesh: pv.PolyData) -> None:
    """Write ``mesh`` atomically; the format follows the suffix (``.vtp``: ``_write_vtp``)."""
    with atomic_path(path) as tmp:
        if tmp.suffix == ".vtp":
            _write_vtp(tmp, mesh)
        else:
            mesh.save(str(tmp))


def save_mesh_formats(path: str | Path, mesh: pv.PolyData, mesh_format: str = DEFAULT_MESH_FORMAT) -> list[Path]:
    """Write ``mesh`` as the VTP file ``path`` (what every stage reads) and, when ``mesh_format`` is another of
    :data:`ndm.io.formats.MESH_FORMATS`, once more beside it with the same stem in that format.

    Returns:
        the paths written, the VTP first.
    """
    check_mesh_format(mesh_format, "mesh format")
    path = Path(path)
    written = [path]
    save_mesh(path, mesh)
    if mesh_format != DEFAULT_MESH_FORMAT:
        written.append(path.with_suffix(f".{mesh_format}"))
        save_mesh(written[-1], mesh)
    return written


def _reject(record: logging.LogRecord) -> bool:
    """A logging filter that drops every record."""
    return False


@contextlib.contextmanager
def _vtk_errors_raise() -> Iterator[None]:
    """VTK errors raise (``pyvista.VTKExecutionError``) instead of printing to stderr: VTK's console log, pyvista's
    warnings and the messages pyvista forwards to the root logger are all kept off the terminal."""
    root = logging.getLogger()
    root.addFilter(_reject)
    cutoff = vtkLogger.GetCurrentVerbosityCutoff()
    vtkLogger.SetStderrVerbosity(vtkLogger.VERBOSITY_OFF)
    try:
        with pv.VtkErrorCatcher(raise_errors=True, send_to_logging=False), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            yield
    finally:
        vtkLogger.SetStderrVerbosity(cutoff)
        root.removeFilter(_reject)


def _first_reason(err: Exception) -> str:
    """The first informative line of a reader error (VTK's start with an ``ERROR: In FILE, line N`` line)."""
    lines = [line.strip() for line in str(err).splitlines() if line.strip() and not line.startswith("ERROR: In")]
    return lines[0][:200] if lines else type(err).__name__


def load_mesh(path: str | Path) -> pv.PolyData:
    """Read a surface mesh (an unstructured grid is reduced to its surface).

    Raises:
        InputError: the file is missing, unreadable, not a mesh (e.g. a NIfTI image) or empty.
    """
    path = Path(path)
    if not path.exists():
        raise InputError(path, "mesh file not found", "run the stage that writes it first")
    fix = "give a .vtp, .vtk, .ply, .stl or .obj surface mesh"
    try:
        with _vtk_errors_raise():
            mesh = pv.read(str(path))
    except Exception as err:  # VTK readers raise many types
        raise InputError(path, f"not a readable mesh ({_first_reason(err)})", fix) from None
    if isinstance(mesh, pv.UnstructuredGrid):
        mesh = mesh.extract_surface()
    if not isinstance(mesh, pv.PolyData):
        raise InputError(path, f"not a surface mesh (pyvista reads it as {type(mesh).__name__})", fix)
    if mesh.n_points == 0 or mesh.n_cells == 0:
        raise InputError(path, "mesh is empty", "check the stage that wrote it")
    return mesh
