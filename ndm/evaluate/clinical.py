"""Clinical indices: LV/RV volumes, ejection fractions and LV myocardial mass, from meshes and from label maps.

Mesh volumes: every open boundary loop of a surface (the LV base, the RV valve openings) is closed by a
planar-ish fan cap around the loop's centroid (``cap_mesh``); the enclosed volume then follows from the
divergence theorem, ``V = |sum_f v0 . (v1 x v2)| / 6`` over the capped triangles (``enclosed_volume_ml``).
The cap triangles traverse each boundary edge against the direction it has in its own face, so a
consistently wound surface stays consistently wound once capped. A closed mesh is left as it is.

Label-map volumes: voxel counting (``LabelVolume.volume_ml``): LV blood pool, LV myocardium, RV blood pool.
Each phase also gets the LV long-axis length ``lv_length_mm`` (``ndm.evaluate.sphericity``: basal plane to
apex, of the ``lv_endo`` mesh or of the LV blood pool).

Indices (per subject, from an ED and an ES volume set): ``lv_edv_ml``, ``lv_esv_ml``,
``lv_ef_pct = 100 (EDV - ESV) / EDV``, ``lv_mass_g = 1.05 g/mL x myocardial volume at ED`` (meshes: capped
epicardium minus capped endocardium), ``rv_edv_ml``, ``rv_esv_ml``, ``rv_ef_pct``, the stroke volumes
``lv_sv_ml = LV EDV - LV ESV`` and ``rv_sv_ml``, and the LV sphericity index at ED and ES,
``lv_sphericity_ed = LV EDV / (pi L_ED^3 / 6)`` and ``lv_sphericity_es`` (``docs/metrics.md``).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pandas as pd
import pyvista as pv

from ndm.anatomy import MYOCARDIAL_DENSITY_G_PER_ML, LabelMap
from ndm.evaluate.sphericity import label_long_axis_mm, mesh_long_axis_mm, sphericity_index
from ndm.geometry.boundary import boundary_loops
from ndm.io.mesh import load_mesh, triangles
from ndm.io.nifti import LabelVolume

#: Index columns of the clinical tables, in order.
INDICES: tuple[str, ...] = ("lv_edv_ml", "lv_esv_ml", "lv_ef_pct", "lv_mass_g", "rv_edv_ml", "rv_esv_ml", "rv_ef_pct",
                            "lv_sv_ml", "rv_sv_ml", "lv_sphericity_ed", "lv_sphericity_es")
#: Per subject and phase measures the indices are computed from: volumes (mL) and the LV long-axis length (mm).
VOLUMES: tuple[str, ...] = ("lv_blood_ml", "lv_myo_ml", "rv_blood_ml", "lv_length_mm")


# ----------------------------------------------------------------------------------------------------
# capping and enclosed volume
# ----------------------------------------------------------------------------------------------------
def cap_mesh(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Close every boundary loop with a fan of triangles around the loop's centroid (a new vertex).

    Returns:
        ``(V + L, 3)`` vertices and ``(F + sum_loops k, 3)`` faces (``L`` loops); unchanged when closed.
    """
    vertices = np.asarray(vertices, dtype=float)
    faces = np.asarray(faces, dtype=np.int64)
    new_vertices = [vertices]
    new_faces = [faces]
    n = len(vertices)
    for loop in boundary_loops(faces):
        centre = n
        n += 1
        new_vertices.append(vertices[loop].mean(axis=0, keepdims=True))
        # boundary edge a -> b lies in its face as a -> b; the cap traverses it b -> a
        a, b = loop, np.roll(loop, -1)
        new_faces.append(np.stack([b, a, np.full_like(a, centre)], axis=1))
    return np.vstack(new_vertices), np.vstack(new_faces)


def enclosed_volume_ml(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Volume (mL) enclosed by a closed, consistently wound triangle mesh in mm (divergence theorem)."""
    tri = np.asarray(vertices, dtype=float)[np.asarray(faces, dtype=np.int64)]
    tri = tri - tri.reshape(-1, 3).mean(axis=0)  # better conditioning far from the origin
    signed = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() / 6.0
    return float(abs(signed) / 1000.0)


def capped_volume_ml(mesh: pv.PolyData) -> float:
    """Volume (mL) of a surface mesh after fan-capping its open boundary loops."""
    return enclosed_volume_ml(*cap_mesh(*triangles(mesh)))


# ----------------------------------------------------------------------------------------------------
# volumes of one subject and phase
# ----------------------------------------------------------------------------------------------------
def mesh_volumes(mesh_dir: str | Path) -> dict[str, float]:
    """``lv_blood_ml`` (capped endo), ``lv_myo_ml`` (capped epi - capped endo), ``rv_blood_ml`` and
    ``lv_length_mm`` (the endocardium's long-axis length, ``mesh_long_axis_mm``) of one folder."""
    mesh_dir = Path(mesh_dir)
    endo_mesh = load_mesh(mesh_dir / "lv_endo.vtp")
    endo = capped_volume_ml(endo_mesh)
    epi = capped_volume_ml(load_mesh(mesh_dir / "lv_epi.vtp"))
    rv = capped_volume_ml(load_mesh(mesh_dir / "rv.vtp"))
    return {"lv_blood_ml": endo, "lv_myo_ml": epi - endo, "rv_blood_ml": rv,
            "lv_length_mm": mesh_long_axis_mm(*triangles(endo_mesh))}


def voxel_volumes(volume: LabelVolume, labels: LabelMap) -> dict[str, float]:
    """Voxel-count volumes (mL) of the LV blood pool, the LV myocardium and the RV blood pool, and the LV
    blood pool's long-axis length ``lv_length_mm`` (``label_long_axis_mm``)."""
    return {
        "lv_blood_ml": volume.volume_ml(labels.lv_blood_pool),
        "lv_myo_ml": volume.volume_ml(labels.lv_myocardium),
        "rv_blood_ml": volume.volume_ml(labels.rv_blood_pool),
        "lv_length_mm": label_long_axis_mm(volume, labels),
    }


def ejection_fraction_pct(edv: float, esv: float) -> float:
    """``100 (EDV - ESV) / EDV``; NaN when EDV is not positive or either volume is missing."""
    if not np.isfinite(edv) or not np.isfinite(esv) or edv <= 0:
        return float("nan")
    return float(100.0 * (edv - esv) / edv)


def stroke_volume_ml(edv: float, esv: float) -> float:
    """``EDV - ESV`` (mL); NaN when either volume is missing."""
    return float(edv - esv) if np.isfinite(edv) and np.isfinite(esv) else float("nan")


def indices_from_volumes(ed: Mapping[str, float] | None, es: Mapping[str, float] | None) -> dict[str, float]:
    """Clinical indices from the ED and ES volume sets (either may be ``None``: its indices are NaN). A set
    without ``lv_length_mm`` (a table written before it existed, Simpson's volumes) gives NaN sphericity."""
    nan = float("nan")
    ed = {k: nan for k in VOLUMES} | dict(ed or {})
    es = {k: nan for k in VOLUMES} | dict(es or {})
    return {
        "lv_edv_ml": float(ed["lv_blood_ml"]),
        "lv_esv_ml": float(es["lv_blood_ml"]),
        "lv_ef_pct": ejection_fraction_pct(ed["lv_blood_ml"], es["lv_blood_ml"]),
        "lv_mass_g": float(MYOCARDIAL_DENSITY_G_PER_ML * ed["lv_myo_ml"]),
        "rv_edv_ml": float(ed["rv_blood_ml"]),
        "rv_esv_ml": float(es["rv_blood_ml"]),
        "rv_ef_pct": ejection_fraction_pct(ed["rv_blood_ml"], es["rv_blood_ml"]),
        "lv_sv_ml": stroke_volume_ml(ed["lv_blood_ml"], es["lv_blood_ml"]),
        "rv_sv_ml": stroke_volume_ml(ed["rv_blood_ml"], es["rv_blood_ml"]),
        "lv_sphericity_ed": sphericity_index(ed["lv_blood_ml"], ed["lv_length_mm"]),
        "lv_sphericity_es": sphericity_index(es["lv_blood_ml"], es["lv_length_mm"]),
    }


def indices_table(volumes: pd.DataFrame) -> pd.DataFrame:
    """Per-subject indices from a volume table (``method, subject, phase`` + ``VOLUMES``).

    Returns:
        one row per ``(method, subject)``: ``method, subject`` + ``INDICES``.
    """
    rows = []
    for (method, subject), group in volumes.groupby(["method", "subject"], sort=False):
        by_phase = {r["phase"]: r for r in group.to_dict("records")}
        rows.append({"method": method, "subject": subject,
                     **indices_from_volumes(by_phase.get("ED"), by_phase.get("ES"))})
    return pd.DataFrame(rows, columns=["method", "subject", *INDICES])


def clinical_table(method_volumes: pd.DataFrame, truth_volumes: pd.DataFrame) -> pd.DataFrame:
    """Per-subject indices of every method, the voxel truth, and the errors (method minus truth).

    Args:
        method_volumes: ``method, subject, phase`` + ``VOLUMES`` from capped meshes.
        truth_volumes: ``subject, phase`` + ``VOLUMES`` from label maps (voxel counting).

    Returns:
        ``method, subject`` + ``INDICES`` + ``truth_<index>`` + ``error_<index>``.
    """
    pred = indices_table(method_volumes)
    truth = indices_table(truth_volumes.assign(method="truth")).drop(columns="method")
    truth = truth.rename(columns={k: f"truth_{k}" for k in INDICES})
    table = pred.merge(truth, on="subject", how="left")
    for k in INDICES:
        table[f"error_{k}"] = table[k] - table[f"truth_{k}"]
    return table[["method", "subject", *INDICES, *[f"truth_{k}" for k in INDICES], *[f"error_{k}" for k in INDICES]]]


def clinical_summary(table: pd.DataFrame) -> pd.DataFrame:
    """Per method: number of subjects, mean absolute error of each index (``mae_<index>``) and mean error (bias)."""
    rows = []
    for method, group in table.groupby("method", sort=False):
        row = {"method": method, "n_subjects": int(group["subject"].nunique())}
        for k in INDICES:
            err = group[f"error_{k}"].astype(float)
            row[f"mae_{k}"] = float(err.abs().mean()) if err.notna().any() else float("nan")
            row[f"bias_{k}"] = float(err.mean()) if err.notna().any() else float("nan")
        rows.append(row)
    return pd.DataFrame(rows, columns=["method", "n_subjects", *[f"mae_{k}" for k in INDICES],
                                       *[f"bias_{k}" for k in INDICES]])
