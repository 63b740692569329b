"""The mean shape of a cohort per phase: mean parameter functions through the primitive, in mm.

Per surface, the primitive is built in millimetres from the cohort means of the subjects' own parameters:
a0 (mm), the ratios a1(u), a2(u), a3(u) (and the RV's a1_septal(u)) as they are, the offsets exo(u), eyo(u)
(mm), the centre (mm) and the mean unit quaternion (the principal eigenvector of sum q q^T, Markley et al.
2007, which ignores the sign ambiguity of q). The mesh lies in the heart-aligned frame of the reconstructions
(mm, origin at the normalisation centre, z apex -> base, +y towards the RV), not in any scanner frame.

The mesh of a surface has one u-row per parameter u-row (the knots), so parameter values are used exactly,
and ``n_v`` columns, in the vertex order of :mod:`ndm.model.topology`.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Mapping

import numpy as np
import pandas as pd
import pyvista as pv
import torch

from ndm.anatomy import PHASES, SURFACES
from ndm.atlas.aggregate import params_paths, read_params
from ndm.checks import require_columns
from ndm.io.atomic import atomic_path
from ndm.io.mesh import save_mesh, to_polydata
from ndm.model.primitive import PrimitiveParams, superquadric_points
from ndm.model.topology import faces
from ndm.prepare.qc import COLOURS
from ndm.reconstruct import combined_mesh

POLE_SNAP = 1e-4
"""A u-range end within this many radians of +-pi/2 is taken as the pole (params.csv rounds u)."""
PROFILE = ("a1", "a2", "a3", "exo_mm", "eyo_mm")
POSE = ("centre_x_mm", "centre_y_mm", "centre_z_mm", "quat_w", "quat_x", "quat_y", "quat_z")


def mean_quaternion(quaternions: np.ndarray) -> np.ndarray:
    """(N, 4) unit quaternions (w, x, y, z) -> their average unit quaternion (sign chosen with w >= 0)."""
    q = np.asarray(quaternions, float)
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    _, vectors = np.linalg.eigh(q.T @ q)
    mean = vectors[:, -1]
    return mean if mean[0] >= 0 else -mean


def u_range_of(u: np.ndarray) -> tuple[float, float]:
    """(u_min, u_max) of a table's u-rows, ends within ``POLE_SNAP`` of +-pi/2 snapped onto the pole."""
    snap = lambda x: math.copysign(math.pi / 2, x) if abs(abs(x) - math.pi / 2) < POLE_SNAP else float(x)  # noqa: E731
    return snap(float(np.min(u))), snap(float(np.max(u)))


def mean_surface_table(tables: list[pd.DataFrame], surface: str) -> pd.DataFrame:
    """Row-wise mean over subjects of one surface's u-rows (ordered by u_index, else by u)."""
    parts = []
    for table in tables:
        rows = table[table["surface"] == surface]
        key = "u_index" if "u_index" in rows else "u"
        parts.append(rows.sort_values(key).reset_index(drop=True))
    n_rows = {len(p) for p in parts}
    if len(n_rows) != 1:
        raise ValueError(f"surface {surface}: subjects have different numbers of u-rows {sorted(n_rows)}; "
                         "reconstruct every subject with the same model")
    columns = ["u", "a0_mm", *PROFILE, *POSE] + (["a1_septal"] if surface == "rv" else [])
    if surface == "rv" and all("septal_power" in part for part in parts):  # tables of 2026-12-24 on
        columns.append("septal_power")
    for k, part in enumerate(parts):
        require_columns(part, columns, None, f"subject table {k} of surface {surface}",
                        "rerun the reconstruct rule (params.csv with pose columns)")
    stacked = np.stack([p.loc[:, columns].to_numpy(float) for p in parts])  # (N, U, C)
    mean = pd.DataFrame(stacked.mean(axis=0), columns=columns)
    quats = np.stack([p.loc[0, list(POSE[3:])].to_numpy(float) for p in parts])
    mean.loc[:, list(POSE[3:])] = mean_quaternion(quats)
    mean.insert(0, "surface", surface)
    return mean


def primitive_from_table(rows: pd.DataFrame, surface: str) -> tuple[PrimitiveParams, tuple[float, float]]:
    """A one-subject primitive in mm (float64) from one surface's rows of a params.csv-like table."""
    rows = rows.sort_values("u_index" if "u_index" in rows else "u")
    lo, hi = u_range_of(rows["u"].to_numpy(float))
    n_u = len(rows)
    knots = torch.linspace(lo, hi, n_u, dtype=torch.float64)
    t = lambda c: torch.tensor(rows[c].to_numpy(float), dtype=torch.float64)[None]  # noqa: E731
    first = rows.iloc[0]
    params = PrimitiveParams(
        a0=torch.tensor([float(first["a0_mm"])], dtype=torch.float64),
        a1=t("a1"), a2=t("a2"), a3=t("a3"), exo=t("exo_mm"), eyo=t("eyo_mm"),
        centre=torch.tensor([[float(first[c]) for c in POSE[:3]]], dtype=torch.float64),
        quaternion=torch.tensor([[float(first[c]) for c in POSE[3:]]], dtype=torch.float64),
        u_knots=knots.double(),
        a1_septal=t("a1_septal") if surface == "rv" else None,
        septal_power=_septal_power(rows) if surface == "rv" else None,
    )
    return params, (lo, hi)


def _septal_power(rows: pd.DataFrame) -> torch.Tensor | None:
    """(1,) the RV septum's profile exponent of a table's rows; None (the half-ellipse, p = 1) for tables written
    before the column existed."""
    if "septal_power" not in rows or rows["septal_power"].isna().all():
        return None
    return torch.tensor([float(rows["septal_power"].iloc[0])], dtype=torch.float64)


def surface_mesh(rows: pd.DataFrame, surface: str, n_v: int = 100) -> pv.PolyData:
    """The posed primitive of one surface's rows as a mesh in mm (one mesh u-row per parameter u-row)."""
    params, u_range = primitive_from_table(rows, surface)
    n_u = len(rows)
    v = torch.arange(n_v, dtype=torch.float64) * (2 * math.pi / n_v)
    points = superquadric_points(params, params.u_knots, v)[0].numpy()
    return to_polydata(points, faces(surface, n_u, n_v, u_range).numpy())


def mean_meshes(tables: list[pd.DataFrame], n_v: int = 100) -> dict[str, pv.PolyData]:
    """surface -> mean-shape mesh (mm) of the subjects' params tables of one phase."""
    if not tables:
        raise ValueError("the mean shape needs at least one subject")
    return {s: surface_mesh(mean_surface_table(tables, s), s, n_v) for s in SURFACES}


def write_mean_shapes(tables_by_phase: Mapping[str, list[pd.DataFrame]], out_vtp: Mapping[str, str | Path],
                      out_png: str | Path | None = None, n_v: int = 100) -> dict[str, pv.PolyData]:
    """Write ``mean_{phase}.vtp`` (all surfaces, ``surface`` point/cell arrays) and the side-by-side picture."""
    combined = {}
    for phase, path in out_vtp.items():
        tables = tables_by_phase.get(phase, [])
        if not tables:
            raise ValueError(f"no reconstructed subject of phase {phase}: the mean {phase} shape needs one")
        combined[phase] = combined_mesh(mean_meshes(tables, n_v))
        combined[phase].field_data["n_subjects"] = np.array([len(tables)])
        save_mesh(path, combined[phase])
    if out_png is not None:
        render_mean_shapes(combined, out_png, {p: len(tables_by_phase[p]) for p in combined})
    return combined


def render_mean_shapes(combined: Mapping[str, pv.PolyData], out_png: str | Path,
                       n_subjects: Mapping[str, int] | None = None, window_size: tuple[int, int] = (1400, 700)
                       ) -> None:
    """ED and ES mean shapes side by side (off-screen pyvista), same camera, surfaces coloured."""
    phases = [p for p in PHASES if p in combined] + [p for p in combined if p not in PHASES]
    plotter = pv.Plotter(off_screen=True, window_size=list(window_size), shape=(1, len(phases)))
    plotter.set_background("white")
    for k, phase in enumerate(phases):
        plotter.subplot(0, k)
        mesh = combined[phase]
        for index, surface in enumerate(SURFACES):
            part = mesh.extract_cells(np.flatnonzero(mesh.cell_data["surface"] == index)).extract_surface(algorithm="dataset_surface")
            plotter.add_mesh(part, color=COLOURS[surface], opacity=0.35 if surface == "lv_epi" else 1.0,
                             smooth_shading=True)
        n = f" (n = {n_subjects[phase]})" if n_subjects else ""
        plotter.add_text(f"mean {phase} shape{n}", font_size=12, color="black")
        plotter.camera_position = [(-220.0, -160.0, 60.0), (0.0, 0.0, 0.0), (0.0, 0.0, 1.0)]
        plotter.reset_camera()
    plotter.link_views()
    with atomic_path(out_png) as tmp:
        plotter.screenshot(str(tmp))
    plotter.close()


def mean_shapes_from_files(paths, out_vtp: Mapping[str, str | Path], out_png: str | Path | None = None,
                           n_v: int = 100) -> dict[str, pv.PolyData]:
    """:func:`write_mean_shapes` from ``.../{subject}/{phase}/params.csv`` paths (checked, errors name the file)."""
    by_phase: dict[str, list[pd.DataFrame]] = {}
    for (_, phase), path in params_paths(paths).items():
        table = read_params(path)
        require_columns(table, POSE, path, "parameter table", "rerun the reconstruct rule with the current ndm")
        by_phase.setdefault(phase, []).append(table)
    return write_mean_shapes(by_phase, out_vtp, out_png, n_v)
