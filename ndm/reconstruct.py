"""Inference: a sparse cloud in world mm -> the three reconstructed meshes in world mm and their parameters.

Steps: estimate the normalisation frame from the cloud, resample it to the model's input size, one forward
pass (optionally followed by test-time refinement on the input cloud, ``ndm.refine``), map every vertex
back to millimetres through the inverse frame, and write the meshes, a combined mesh with a ``surface``
array, and the parameter functions (lengths in mm).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pandas as pd
import pyvista as pv
import torch

from ndm.anatomy import SURFACES, VIEWS
from ndm.errors import InputError
from ndm.geometry.alignment import align_to_points
from ndm.io.atomic import atomic_path, write_json
from ndm.io.formats import DEFAULT_MESH_FORMAT
from ndm.io.mesh import save_mesh_formats, to_polydata
from ndm.io.points import load_points
from ndm.model import NDM, NDMOutput
from ndm.model.ensemble import mean_output
from ndm.model.fold_guard import unfold
from ndm.prepare.normalise import Frame, estimate_frame, long_axis_from_planes
from ndm.refine import RefineSettings, SliceGeometry, refine_prediction
from ndm.train.checkpoint import Checkpoint, load_checkpoint
from ndm.train.data import resample_indices

@dataclass
class Reconstruction:
    """Result of one subject and phase.

    Attributes:
        meshes: surface -> mesh in world mm.
        parameters: one row per surface and u-row (see :func:`parameter_frame`); None for methods without
            parameter functions (the template baseline).
        frame: the normalisation frame used.
        output: the raw model output (normalised frame), None for the template baseline.
        slice_shifts: per slice, the in-plane shift the refinement estimated (see :func:`shift_table`), or None.
        alignment: ``(4, 4)`` homogeneous map of the final alignment to the input points (model frame; see
            :func:`aligned_output`), or None when none was made.
    """

    meshes: dict[str, pv.PolyData]
    parameters: pd.DataFrame | None
    frame: Frame
    output: NDMOutput | None
    slice_shifts: pd.DataFrame | None = None
    alignment: np.ndarray | None = None


def cloud_tensors(cloud: pd.DataFrame, frame: Frame, n_points: int, seed: int) -> tuple[torch.Tensor, ...]:
    """``(1, N, 3)`` normalised points, ``(1, N)`` surface labels and ``(1, N)`` views, resampled to ``n_points``."""
    xyz = frame.to_model(cloud[["x", "y", "z"]].to_numpy(float)).astype(np.float32)
    idx = resample_indices(len(xyz), n_points, np.random.default_rng(seed))
    labels = cloud["surface"].map(SURFACES.index).to_numpy(np.int64)[idx]
    views = cloud["view"].map(VIEWS.index).to_numpy(np.int64)[idx]
    return torch.from_numpy(xyz[idx])[None], torch.from_numpy(labels)[None], torch.from_numpy(views)[None]


def parameter_frame(output: NDMOutput, frame: Frame) -> pd.DataFrame:
    """Parameter functions per surface and u-row of subject 0, lengths in mm (divided by the frame's scale).

    Columns: surface, u_index, u (rad), a0_mm, a1, a2, a3, a1_septal and septal_power (the exponent p of the
    septum's profile; RV only, else NaN), the derived lengths
    a1p_mm = a0 a1 cos u, a2p_mm = a0 a2 cos u, a3p_mm = a0 a3 sin u (a1p_septal_mm for the RV), the axis
    offsets exo_mm, eyo_mm, and the pose in the heart-aligned frame (the model frame in mm: origin at the
    frame centre, z apex -> base, +y towards the RV): centre_{x,y,z}_mm and the unit quaternion
    quat_{w,x,y,z}. Pose columns repeat on every row of a surface; ``frame.json`` maps them to the scanner (the final
    alignment to the points, ``alignment.json``, comes after them).
    """
    rows = []
    for surface in SURFACES:
        table = NDM.parameter_table(output, surface)
        params = output[surface].params
        u = table["u"].cpu().numpy()
        a0 = float(table["a0"][0, 0]) / frame.scale
        centre_mm = params.centre[0].detach().cpu().numpy() / frame.scale
        quaternion = params.quaternion[0].detach().cpu().numpy()
        quaternion = quaternion / np.linalg.norm(quaternion)
        for i, ui in enumerate(u):
            row = {"surface": surface, "u_index": i, "u": float(ui), "a0_mm": a0}
            for name in ("a1", "a2", "a3"):
                row[name] = float(table[name][0, i])
            for name in ("a1_septal", "septal_power"):
                row[name] = float(table[name][0, i]) if name in table else np.nan
            row["a1p_mm"] = a0 * row["a1"] * np.cos(ui)
            row["a2p_mm"] = a0 * row["a2"] * np.cos(ui)
            row["a3p_mm"] = a0 * row["a3"] * np.sin(ui)
            row["a1p_septal_mm"] = a0 * row["a1_septal"] * np.cos(ui)
            row["exo_mm"] = float(table["exo"][0, i]) / frame.scale
            row["eyo_mm"] = float(table["eyo"][0, i]) / frame.scale
            row.update({f"centre_{axis}_mm": float(c) for axis, c in zip("xyz", centre_mm)})
            row.update({f"quat_{axis}": float(q) for axis, q in zip("wxyz", quaternion)})
            rows.append(row)
    return pd.DataFrame(rows)


def slice_geometry(cloud: pd.DataFrame, planes: dict, frame: Frame) -> SliceGeometry:
    """Each point's slice and the slices' in-plane axes (planes JSON ``axis_u``, ``axis_v``) in the model
    frame; a plane missing from the JSON gets zero axes (its points cannot move)."""
    known = {p["name"]: p for p in planes.get("planes", [])}
    names = sorted(set(cloud["plane"]))
    axes = np.zeros((len(names), 2, 3), dtype=np.float32)
    for k, name in enumerate(names):
        if name in known:
            axes[k] = np.array([known[name]["axis_u"], known[name]["axis_v"]], float) @ frame.rotation.T
    index = cloud["plane"].map({n: k for k, n in enumerate(names)}).to_numpy(np.int64)
    plane_of = {s: torch.from_numpy(index[(cloud["surface"] == s).to_numpy()]) for s in SURFACES}
    return SliceGeometry(plane_of, torch.from_numpy(axes), names)


def shift_table(shifts: torch.Tensor, slices: SliceGeometry, cloud: pd.DataFrame, frame: Frame) -> pd.DataFrame:
    """One row per slice: ``plane, view, shift_u_mm, shift_v_mm, shift_mm`` (the estimated in-plane shift)."""
    mm = shifts.cpu().numpy().astype(float) / frame.scale
    views = cloud.groupby("plane")["view"].first()
    return pd.DataFrame({"plane": slices.names, "view": [views[n] for n in slices.names], "shift_u_mm": mm[:, 0],
                         "shift_v_mm": mm[:, 1], "shift_mm": np.linalg.norm(mm, axis=1)})


def reconstruct_cloud(cloud: pd.DataFrame, checkpoint: Checkpoint, resolution: tuple[int, int] | None = None,
                      refine: RefineSettings = RefineSettings(), seed: int = 0, planes: dict | None = None,
                      source: str = "") -> Reconstruction:
    """Reconstruct one cloud (columns x, y, z, surface, view, plane; world mm) with a trained checkpoint:
    one forward pass (the mean of ``refine.passes`` passes over seeds ``seed``, ``seed + 1``, ... of the encoder's
    input draw), then ``refine.steps`` of test-time refinement on every input point (0 = none), then the alignment of
    ``refine.align`` to the points (``aligned_output``); a fold the flow made in a mesh is repaired last
    (``ndm.model.fold_guard``).
    ``planes`` (the cloud's planes JSON) gives the long axis (SAX normal) and the slices' in-plane axes for shift
    estimation; the section term needs only the cloud's ``plane`` column."""
    model, stage = checkpoint.model.eval(), checkpoint.stage
    long_axis = long_axis_from_planes(planes) if planes else None
    frame = estimate_frame(cloud, extent=checkpoint.extent, long_axis=long_axis, source=source)
    draws = [cloud_tensors(cloud, frame, model.config.encoder.n_points, seed + k) for k in range(refine.passes)]
    points, labels, views = (torch.cat(parts) for parts in zip(*draws))
    xyz = frame.to_model(cloud[["x", "y", "z"]].to_numpy(float)).astype(np.float32)
    targets = slices = None
    if refine.steps > 0 or refine.field_steps > 0:
        targets = {s: torch.from_numpy(xyz[(cloud["surface"] == s).to_numpy()])[None] for s in SURFACES}
        if refine.slice_shifts and not planes:
            raise InputError(source or None, "slice-shift estimation needs the cloud's planes JSON",
                             "pass --planes or set reconstruct.refine.slice_shifts: false")
        if refine.slice_shifts or refine.section > 0:
            slices = slice_geometry(cloud, planes or {}, frame)
    refined = refine_prediction(model, points, labels, stage, refine, views, targets, resolution, slices)
    shifts = None if refined.shifts is None else shift_table(refined.shifts, slices, cloud, frame)
    output, alignment = aligned_output(mean_output(refined.output) if refine.passes > 1 else refined.output,
                                       {s: xyz[(cloud["surface"] == s).to_numpy()] for s in SURFACES}, refine.align)
    output = unfold(output)  # after the alignment: its rounding must not turn a contact into a crossing
    return Reconstruction(meshes_in_world(output, frame), parameter_frame(output, frame), frame, output, shifts,
                          alignment)


def aligned_output(output: NDMOutput, points: dict[str, np.ndarray], kind: str
                   ) -> tuple[NDMOutput, np.ndarray | None]:
    """``output`` (subject 0) with every surface's vertices and posed primitive carried by the one map of ``kind``
    that aligns the surfaces to their ``points`` (surface -> ``(P, 3)``, model frame; ``align_to_points``), and
    that map as a ``(4, 4)`` homogeneous matrix; ``output`` itself and None for ``none``. The map is invertible
    with a positive determinant, so folds, nesting and vertex correspondence are as predicted (up to the rounding
    of the mapped vertices, which is why the fold guard runs after it)."""
    if kind == "none":
        return output, None
    vertices = {s: output[s].vertices[0].detach().cpu().numpy().astype(float) for s in SURFACES}
    matrix, offset = align_to_points(vertices, points, kind)
    m = torch.as_tensor(matrix, dtype=output[SURFACES[0]].vertices.dtype)
    t = torch.as_tensor(offset, dtype=m.dtype)
    surfaces = {s: replace(out, vertices=out.vertices @ m.T + t, global_vertices=out.global_vertices @ m.T + t)
                for s, out in output.surfaces.items()}
    homogeneous = np.eye(4)
    homogeneous[:3, :3], homogeneous[:3, 3] = matrix, offset
    return replace(output, surfaces=surfaces), homogeneous


def meshes_in_world(output: NDMOutput, frame: Frame) -> dict[str, pv.PolyData]:
    """Subject 0's surfaces of a model output, mapped back to world mm through ``frame``."""
    meshes = {}
    for surface in SURFACES:
        vertices = frame.to_world(output[surface].vertices[0].detach().cpu().numpy())
        meshes[surface] = to_polydata(vertices, output[surface].faces.cpu().numpy())
    return meshes


def combined_mesh(meshes: dict[str, pv.PolyData]) -> pv.PolyData:
    """All surfaces in one mesh, with point and cell arrays ``surface`` (index into SURFACES)."""
    parts = []
    for index, surface in enumerate(SURFACES):
        part = meshes[surface].copy()
        part.point_data["surface"] = np.full(part.n_points, index, dtype=np.int32)
        part.cell_data["surface"] = np.full(part.n_cells, index, dtype=np.int32)
        parts.append(part)
    merged = pv.merge(parts, merge_points=False)
    merged.field_data["surface_names"] = np.array(SURFACES)
    return merged


def write_reconstruction(result: Reconstruction, out_dir: str | Path, mesh_format: str = DEFAULT_MESH_FORMAT) -> None:
    """Write ``{lv_endo,lv_epi,rv}.vtp``, ``combined.vtp``, ``params.csv`` (methods with parameter functions)
    , ``frame.json``, when shifts were estimated ``slice_shifts.csv`` and, when the result was aligned to its points,
    ``alignment.json`` (that map, ``model_frame`` and ``world_mm``, 4 x 4 homogeneous) into ``out_dir``. With another
    ``mesh_format`` (:data:`ndm.io.formats.MESH_FORMATS`) the four meshes are also written in it, same stems."""
    out = Path(out_dir)
    for surface, mesh in result.meshes.items():
        save_mesh_formats(out / f"{surface}.vtp", mesh, mesh_format)
    save_mesh_formats(out / "combined.vtp", combined_mesh(result.meshes), mesh_format)
    if result.parameters is not None:
        with atomic_path(out / "params.csv") as tmp:
            result.parameters.to_csv(tmp, index=False, float_format="%.6g")
    write_json(out / "frame.json", result.frame.to_json())
    if result.alignment is not None:
        world = np.linalg.inv(result.frame.matrix) @ result.alignment @ result.frame.matrix
        write_json(out / "alignment.json", {"model_frame": result.alignment.tolist(), "world_mm": world.tolist()})
    if result.slice_shifts is not None:
        with atomic_path(out / "slice_shifts.csv") as tmp:
            result.slice_shifts.to_csv(tmp, index=False, float_format="%.4f")


def read_planes(planes_json: str | Path | None) -> dict | None:
    """The planes JSON of a cloud (slicing or ``ndm import-gp``), or None."""
    return json.loads(Path(planes_json).read_text()) if planes_json else None


def read_cloud(points_csv: str | Path, planes_json: str | Path | None = None) -> tuple[pd.DataFrame, np.ndarray | None]:
    """A sparse cloud and, when its planes JSON is given, the long axis (SAX normal) it defines."""
    planes = read_planes(planes_json)
    return load_points(points_csv, min_points_per_surface=3), long_axis_from_planes(planes) if planes else None


def reconstruct(points_csv: str | Path, model_path: str | Path, out_dir: str | Path,
                resolution: tuple[int, int] | None = None, refine: RefineSettings = RefineSettings(),
                seed: int = 0, planes_json: str | Path | None = None,
                mesh_format: str = DEFAULT_MESH_FORMAT) -> Reconstruction:
    """``ndm reconstruct``: read a cloud and a ``model.pt``, write the reconstruction into ``out_dir``.

    ``refine`` sets the test-time refinement (default: none). With ``planes_json`` (slice planes of the
    cloud) the long axis is the SAX planes' normal. ``mesh_format``: the meshes also in that format.
    """
    checkpoint = load_checkpoint(model_path)
    cloud = load_points(points_csv, min_points_per_surface=3)
    result = reconstruct_cloud(cloud, checkpoint, resolution, refine, seed, read_planes(planes_json),
                               source=str(points_csv))
    write_reconstruction(result, out_dir, mesh_format)
    return result
