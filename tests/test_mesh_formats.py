"""Mesh formats: every format of ``ndm.io.formats.MESH_FORMATS`` round-trips a mesh through VTK's writer and
reader with the same vertices (to float32 precision, 1e-4 mm at scanner coordinates of a few hundred mm) and
the same oriented faces; the reconstruction folder keeps its VTP files and adds the chosen format beside them."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import pyvista as pv
from scipy.spatial import cKDTree

from ndm.anatomy import SURFACES
from ndm.io.formats import MESH_FORMATS, check_mesh_format
from ndm.io.mesh import load_mesh, save_mesh_formats, to_polydata, triangles
from ndm.prepare.normalise import Frame
from ndm.reconstruct import Reconstruction, write_reconstruction

#: Coordinate tolerance (mm): STL and PLY store float32, 3e-5 mm resolution at 300 mm from the origin.
TOLERANCE_MM = 1e-4


def _cavity() -> pv.PolyData:
    """An open, irregular triangle mesh far from the origin: a jittered hemisphere (vertex order matters)."""
    sphere = pv.Sphere(radius=25.0, theta_resolution=24, phi_resolution=16).clip(normal="z")
    vertices, faces = triangles(sphere)
    jitter = np.random.default_rng(0).normal(0.0, 0.3, vertices.shape)
    return to_polydata(vertices + jitter + [120.0, -80.0, 310.0], faces)


def _canonical(faces: np.ndarray) -> set[tuple[int, int, int]]:
    """Faces as a set of index triples rotated to start at their smallest index (orientation kept)."""
    out = set()
    for face in faces:
        k = int(np.argmin(face))
        out.add(tuple(int(i) for i in np.roll(face, -k)))
    return out


@pytest.mark.parametrize("mesh_format", MESH_FORMATS)
def test_round_trip_keeps_vertices_and_faces(tmp_path, mesh_format):
    mesh = _cavity()
    written = save_mesh_formats(tmp_path / "lv_endo.vtp", mesh, mesh_format)
    assert written[0] == tmp_path / "lv_endo.vtp" and written[-1] == tmp_path / f"lv_endo.{mesh_format}"
    assert len(written) == (1 if mesh_format == "vtp" else 2)
    vertices, faces = triangles(mesh)
    back_vertices, back_faces = triangles(load_mesh(written[-1]))
    assert len(back_vertices) == len(vertices) and len(back_faces) == len(faces)
    # STL keeps no vertex order (a reader merges the corners of its triangles): match by position
    distance, index = cKDTree(vertices).query(back_vertices)
    assert distance.max() < TOLERANCE_MM and len(np.unique(index)) == len(vertices)
    if mesh_format != "stl":
        assert np.array_equal(index, np.arange(len(vertices)))   # the others keep the order
    assert _canonical(index[back_faces]) == _canonical(faces)


def test_write_reconstruction_keeps_the_vtp_and_adds_the_format(tmp_path):
    meshes = {surface: _cavity() for surface in SURFACES}
    frame = Frame(centre=np.zeros(3), rotation=np.eye(3), scale=1.0)
    write_reconstruction(Reconstruction(meshes, pd.DataFrame({"a": [1]}), frame, None), tmp_path, "ply")
    names = {p.name for p in tmp_path.iterdir()}
    stems = (*SURFACES, "combined")
    assert {f"{stem}.{ext}" for stem in stems for ext in ("vtp", "ply")} <= names
    assert not any(name.endswith((".obj", ".stl", ".vtk")) for name in names)
    assert load_mesh(tmp_path / "combined.ply").n_points == 3 * meshes["rv"].n_points


def test_unknown_format_is_one_line_naming_the_option_and_the_choices():
    assert check_mesh_format("obj", "--format") == "obj"
    with pytest.raises(ValueError, match=r"^mesh_format is 'gltf'; use vtp, vtk, obj, stl or ply$"):
        check_mesh_format("gltf", "mesh_format")


def test_vtp_is_appended_raw_lz4_and_keeps_point_arrays(tmp_path):
    """The VTP that every stage reads: arrays appended as raw LZ4 blocks (not base64 zlib), values kept exactly."""
    mesh = _cavity()
    mesh.point_data["index"] = np.arange(mesh.n_points, dtype=float)
    path = save_mesh_formats(tmp_path / "rv.vtp", mesh)[0]
    header = path.read_bytes().split(b"<AppendedData", 1)
    assert b'compressor="vtkLZ4DataCompressor"' in header[0] and header[1].startswith(b' encoding="raw"')
    back = load_mesh(path)
    assert np.array_equal(back.points, mesh.points) and np.array_equal(back["index"], mesh["index"])
