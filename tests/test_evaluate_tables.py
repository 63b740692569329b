"""Table aggregation (exact means and SDs), Markdown layout, ablation, and the per-method evaluation on disk."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import pyvista as pv

from ndm.anatomy import SURFACES, LabelMap
from ndm.evaluate.subject import METRICS, evaluate_method
from ndm.evaluate.tables import (
    PAPER_LABEL,
    ablation_markdown,
    ablation_table,
    reconstruction_markdown,
    reconstruction_table,
    registration_markdown,
    registration_table,
    write_ablation_table,
    write_evaluation_tables,
)
from ndm.io.mesh import save_mesh
from ndm.io.nifti import save_label_map

RECON_COLUMNS = ["phase", "method", "surface", *METRICS, *[f"{m}_sd" for m in METRICS]]


def hand_table() -> pd.DataFrame:
    """Two methods, two subjects, two phases; metric value = base + subject offset + surface offset."""
    rows = []
    for method, base in (("ndm", 1.0), ("template", 3.0)):
        for subject, s_off in (("s1", 0.0), ("s2", 2.0)):
            for phase, p_off in (("ED", 0.0), ("ES", 10.0)):
                for k, surface in enumerate(SURFACES):
                    value = base + s_off + p_off + k
                    rows.append({"method": method, "subject": subject, "phase": phase, "split": "test",
                                 "surface": surface, **{m: value for m in METRICS}})
    return pd.DataFrame(rows)


def test_reconstruction_table_exact():
    table = reconstruction_table(hand_table())
    assert list(table.columns) == RECON_COLUMNS
    assert len(table) == 2 * 2 * 4
    assert list(table["phase"].unique()) == ["ED", "ES"]
    assert list(table["surface"].iloc[:4]) == ["lv_endo", "lv_epi", "rv", "mean"]
    row = table[(table.phase == "ES") & (table.method == "template") & (table.surface == "lv_epi")].iloc[0]
    # subjects: 3 + 0 + 10 + 1 = 14 and 16 -> mean 15, sample SD sqrt(2)
    assert row["cd_mm"] == pytest.approx(15.0)
    assert row["emd_mm_sd"] == pytest.approx(np.sqrt(2.0))
    mean = table[(table.phase == "ED") & (table.method == "ndm") & (table.surface == "mean")].iloc[0]
    # per-subject surface means: 1 + 1 = 2 and 4 -> 3, SD sqrt(2)
    assert mean["p2f_mm"] == pytest.approx(3.0)
    assert mean["hd95_mm_sd"] == pytest.approx(np.sqrt(2.0))


def test_registration_table_exact():
    reg = hand_table()
    reg = reg[reg.phase == "ED"].drop(columns=["phase", "nc", "enf", "si", "hd95_mm"])
    reg = reg.rename(columns={"emd_mm": "emd_1000_mm"})
    table = registration_table(reg)
    assert list(table.columns) == ["method", "surface", "cd_mm", "emd_1000_mm", "p2f_mm", "cd_mm_sd",
                                   "emd_1000_mm_sd", "p2f_mm_sd"]
    row = table[(table.method == "template") & (table.surface == "rv")].iloc[0]
    # subjects: 3 + 0 + 0 + 2 = 5 and 7 -> mean 6, sample SD sqrt(2)
    assert row["cd_mm"] == pytest.approx(6.0) and row["cd_mm_sd"] == pytest.approx(np.sqrt(2.0))


def test_markdown_rows():
    table = reconstruction_table(hand_table())
    text = reconstruction_markdown(table, "T", n_subjects=2)
    lines = text.splitlines()
    assert any(line.startswith("| ndm | 3.00 ± 1.41 |") for line in lines)   # ED CD, surface mean: 2 and 4
    assert any(line.startswith("| template |") for line in lines)
    # the reference row: the paper's NDM results as ndm/evaluate/tables.py holds them (PAPER_RECONSTRUCTION:
    # ED CD 2.73 mm, ES P2F 0.873 mm; PAPER_REGISTRATION: CD 1.94 mm), not computed here
    assert PAPER_LABEL in text and "2.73" in text and "0.873" in text
    assert "| Method | ED CD (mm) | ED EMD (mm) | ED P2F (mm) | ES CD (mm) | ES EMD (mm) | ES P2F (mm) |" in text
    reg = hand_table()
    reg = reg[reg.phase == "ED"].drop(columns="phase").rename(columns={"emd_mm": "emd_1000_mm"})
    text = registration_markdown(registration_table(reg))
    assert "| ndm |" in text and "1.94" in text and PAPER_LABEL in text
    assert "| Method | CD (mm) | EMD, 1,000 points (mm) | P2F (mm) |" in text


def test_ablation_table_order_and_values():
    table = ablation_table(hand_table(), ["template", "ndm"])
    assert list(table["method"]) == ["template", "template", "ndm", "ndm"]
    assert list(table["phase"]) == ["ED", "ES", "ED", "ES"]
    assert (table["n_subjects"] == 2).all()
    assert table.loc[0, "cd_mm"] == pytest.approx(5.0)   # template ED: 3 + mean subject offset 1 + mean surface 1
    assert "| template | 2 |" in ablation_markdown(table)


def _sphere(radius, res=24, centre=(0.0, 0.0, 0.0)):
    mesh = pv.Sphere(radius=radius, theta_resolution=res, phi_resolution=res, center=centre)
    return mesh


def test_evaluate_method_and_tables_on_disk(tmp_path):
    """Spheres as ground truth and reconstruction, a spherical label map: every table has its rows."""
    cases = []
    for subject, phase, r in (("a", "ED", 20.0), ("a", "ES", 16.0), ("b", "ED", 21.0)):
        gt_dir, rec_dir = tmp_path / "gt" / subject / phase, tmp_path / "rec" / subject / phase
        for k, surface in enumerate(SURFACES):
            save_mesh(gt_dir / f"{surface}.vtp", _sphere(r + 3 * k, 40, (40.0 * (k == 2), 0, 0)))
            save_mesh(rec_dir / f"{surface}.vtp", _sphere(r + 3 * k + 0.5, 20, (40.0 * (k == 2), 0, 0)))
        grid = np.indices((40, 40, 40)).transpose(1, 2, 3, 0) - 20
        data = np.where(np.linalg.norm(grid, axis=-1) < 8, 1, 0).astype(np.int16)
        mask = tmp_path / f"{subject}_{phase}.nii.gz"
        save_label_map(mask, data, np.eye(4))
        cases.append({"subject": subject, "phase": phase, "split": "test", "gt_dir": str(gt_dir),
                      "recon_dir": str(rec_dir), "mask": str(mask)})
    out = tmp_path / "eval"
    evaluate_method("m", cases, out / "metrics.csv", out / "registration.csv", out / "volumes.csv", n_points=200,
                    workers=1)
    metrics = pd.read_csv(out / "metrics.csv")
    assert len(metrics) == 9 and metrics["cd_mm"].between(0.5, 5.0).all()
    registration = pd.read_csv(out / "registration.csv")
    assert list(registration["subject"]) == ["a"] * 3  # b has no ES
    volumes = pd.read_csv(out / "volumes.csv")
    assert volumes.loc[0, "lv_blood_ml"] == pytest.approx(4 / 3 * np.pi * 20.5**3 / 1000, rel=0.05)  # coarse UV sphere
    tables = {k: tmp_path / "tables" / f"{k}.{'md' if k.endswith('_md') else 'csv'}" for k in
              ("metrics", "reconstruction", "reconstruction_md", "registration", "registration_md", "clinical",
               "clinical_summary", "clinical_md")}
    labels = LabelMap(lv_blood_pool=1, lv_myocardium=2, rv_blood_pool=3)
    write_evaluation_tables("c", "test", [out / "metrics.csv"], [out / "registration.csv"], [out / "volumes.csv"],
                            cases, labels, tables)
    recon = pd.read_csv(tables["reconstruction"])
    assert list(recon.columns) == RECON_COLUMNS and len(recon) == 8
    clinical = pd.read_csv(tables["clinical"])
    assert set(clinical["method"]) == {"m", "gt_mesh"}
    voxels = np.count_nonzero(np.linalg.norm(np.indices((40, 40, 40)).transpose(1, 2, 3, 0) - 20, axis=-1) < 8)
    assert clinical.loc[0, "truth_lv_edv_ml"] == pytest.approx(voxels / 1000.0)
    assert "| m |" in tables["clinical_md"].read_text() and "LV sphericity ED" in tables["clinical_md"].read_text()
    row = clinical[(clinical["method"] == "m") & (clinical["subject"] == "a")].iloc[0]
    assert row["lv_sv_ml"] == pytest.approx(4 / 3 * np.pi * (20.5**3 - 16.5**3) / 1000, rel=0.05)   # EDV - ESV
    assert row["lv_sphericity_ed"] == pytest.approx(1.0, rel=0.03)   # a sphere's cavity (coarse UV sphere)
    assert "truth_lv_sphericity_es" in clinical.columns and "error_rv_sv_ml" in clinical.columns
    assert "| m |" in tables["registration_md"].read_text()
    write_ablation_table([out / "metrics.csv"], ["m"], tmp_path / "ablation.csv", tmp_path / "ablation.md")
    assert pd.read_csv(tmp_path / "ablation.csv")["method"].tolist() == ["m", "m"]
