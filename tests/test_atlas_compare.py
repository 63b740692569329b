"""The all-cohorts atlas (ndm.atlas.compare): one group standing for a cohort, the RV shape and mesh-volume
indices per subject, and the summary's differences from the reference cohort, on constant-shape cohorts whose
answers are known."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest
import pyvista as pv

from ndm.anatomy import SURFACES
from ndm.atlas.aggregate import long_table, write_csv
from ndm.atlas.compare import CohortAtlas, cohort_indices, rv_indices, write_comparison
from ndm.io.mesh import save_mesh

N_U = 9
U = np.linspace(-math.pi / 2, math.pi / 6, N_U)


def params(a0: float, rv_a0: float, septal: float = -0.3) -> pd.DataFrame:
    """Constant parameters: a1 0.5, a2 0.4, a3 1 on every surface (RV a1_septal ``septal``)."""
    rows = [{"surface": s, "u": u, "a0_mm": rv_a0 if s == "rv" else a0, "a1": 0.5, "a2": 0.4, "a3": 1.0,
             "a1_septal": septal if s == "rv" else np.nan, "exo_mm": 0.0, "eyo_mm": 0.0}
            for s in SURFACES for u in U]
    return pd.DataFrame(rows)


def cohort(root, name: str, subjects: dict[str, tuple[float, float]], es_scale: float = 0.8,
           septal: float = -0.3) -> tuple[str, dict]:
    """parameters.csv of subjects (subject -> (LV a0, RV a0)) and sphere meshes (LV r, epi r + 8, RV r_rv)."""
    tables, dirs = {}, {}
    for subject, (a0, rv_a0) in subjects.items():
        for phase, scale in (("ED", 1.0), ("ES", es_scale)):
            tables[(subject, phase)] = params(a0 * scale, rv_a0 * scale, septal)
            folder = root / name / subject / phase
            for surface, radius in (("lv_endo", a0 * scale / 2), ("lv_epi", a0 * scale / 2 + 8),
                                    ("rv", rv_a0 * scale / 2)):
                save_mesh(folder / f"{surface}.vtp", pv.Sphere(radius=radius, theta_resolution=40,
                                                               phi_resolution=40).triangulate())
            dirs[(subject, phase)] = folder
    path = root / name / "parameters.csv"
    write_csv(path, long_table(tables))
    return str(path), dirs


def u_mid() -> float:
    s = (np.sin(U) - np.sin(U[0])) / (np.sin(U[-1]) - np.sin(U[0]))
    return float(U[np.argmin(np.abs(s - 0.5))])


def test_rv_shape_indices_of_a_constant_primitive(tmp_path):
    path, _ = cohort(tmp_path, "c", {"s1": (40.0, 60.0)}, septal=-0.2)
    table = rv_indices(pd.read_csv(path, dtype={"subject": str}))
    c = math.cos(u_mid())
    row = table.loc["s1"]
    assert row["rv_a1_mid_ed_mm"] == pytest.approx(60 * 0.5 * c)
    assert row["rv_septal_mid_ed_mm"] == pytest.approx(60 * 0.2 * c)
    assert row["rv_a2_mid_ed_mm"] == pytest.approx(60 * 0.4 * c)
    assert row["rv_septal_ratio"] == pytest.approx(0.4)
    assert row["rv_length_ed_mm"] == pytest.approx(60 * (math.sin(U[-1]) - math.sin(U[0])))
    assert row["rv_contraction_mid"] == pytest.approx(0.8)


def test_one_group_stands_for_a_cohort_and_the_summary_gives_the_differences(tmp_path):
    """Reference: two normal subjects (LV a0 40, RV a0 40) plus one dcm subject that must be left out; the ToF
    cohort's RV is 1.5 x larger (radii +50 %, volume 1.5^3), its LV identical, its contraction 0.9 not 0.8."""
    syn, syn_dirs = cohort(tmp_path, "syn", {"n1": (40.0, 40.0), "n2": (40.0, 40.0), "d1": (80.0, 80.0)})
    truths = []
    for subject, group in (("n1", "normal"), ("n2", "normal"), ("d1", "dcm")):
        truths.append(tmp_path / f"{subject}.json")
        truths[-1].write_text(json.dumps({"subject": subject, "group": group}))
    tof, tof_dirs = cohort(tmp_path, "tof", {"t1": (40.0, 60.0), "t2": (40.0, 60.0)}, es_scale=0.9)
    entries = [CohortAtlas("tof", tof, tof_dirs), CohortAtlas("synthetic", syn, syn_dirs, "normal", truths)]
    out = tmp_path / "atlas"
    indices = write_comparison(entries, "synthetic", out / "atlas.csv", out / "fig8_cohorts.png", out / "summary.md")
    assert pd.read_csv(out / "atlas.csv")["cohort"].unique().tolist() == ["synthetic: normal", "tof"]
    assert sorted(indices.index.get_level_values("subject")) == ["n1", "n2", "t1", "t2"]
    assert (out / "fig8_cohorts.png").stat().st_size > 0
    text = (out / "summary.md").read_text()
    assert "| synthetic: normal | 2 |" in text and "| tof | 2 |" in text
    assert text.count("- **tof**") == 3  # LV, RV shape, volumes
    line = " ".join(x for x in text.splitlines() if x.startswith("- **tof**"))
    assert "RV mid free-wall a1' ED (mm) +" in line and "(+50 %)" in line
    assert "RV/LV EDV ratio +" in line
    tof_rv = indices.xs("tof")["rv_edv_ml"].mean() / indices.xs("synthetic: normal")["rv_edv_ml"].mean()
    assert tof_rv == pytest.approx(1.5 ** 3, rel=1e-6)
    assert "LV mid radius ED (mm) +0.0 (+0 %)" in line
    assert "contraction ES/ED of the mid radius +0.100" in line
    with pytest.raises(ValueError, match="^atlas.groups.synthetic: cohort synthetic has no subject of group 'hcm'"):
        CohortAtlas("synthetic", syn, syn_dirs, "hcm", truths).long()
    with pytest.raises(ValueError, match="^atlas.reference 'nope' is not a configured cohort"):
        write_comparison(entries, "nope", out / "a.csv", out / "b.png", out / "c.md")


def test_indices_without_meshes_keep_the_parameter_indices(tmp_path):
    path, _ = cohort(tmp_path, "c", {"s1": (40.0, 60.0)})
    table = cohort_indices(pd.read_csv(path, dtype={"subject": str}), {})
    assert table.loc["s1", "rv_septal_ratio"] == pytest.approx(0.6) and np.isnan(table.loc["s1", "rv_edv_ml"])
