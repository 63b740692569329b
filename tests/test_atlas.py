"""The population atlas (ndm.atlas): tables, analytic radii, figures, mean shape and the cross-cohort stack.

Fast: params.csv files are built synthetically in tmp_path, no Snakemake and no network.
"""

from __future__ import annotations

import json
import math

import matplotlib.image as mpimg
import numpy as np
import pandas as pd
import pyvista as pv
import torch

from ndm.anatomy import SURFACES
from ndm.atlas.aggregate import (ATLAS_COLUMNS, CONTRACTION_COLUMNS, LONG_COLUMNS, aggregate, group_atlases,
                                 params_paths, stack_cohorts, subject_groups)
from ndm.atlas.mean_shape import mean_quaternion, mean_shapes_from_files, write_mean_shapes
from ndm.atlas.plots import fig8, fig8_cohorts, fig8_groups, fig8_rv
from ndm.atlas.summary import write_summary
from ndm.model.primitive import PrimitiveParams, superquadric_points
from ndm.model.topology import faces
from ndm.reconstruct import combined_mesh

N_U = 12
U_RANGES = {"lv_endo": (-math.pi / 2, math.pi / 6), "lv_epi": (-math.pi / 2, math.pi / 6),
            "rv": (-math.pi / 2, math.pi / 2)}
QUAT_RV = (math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4))


def params_table(rng: np.random.Generator | None = None, a0: float = 40.0, a1: float = 0.5, a2: float = 0.5,
                 a3: float = 1.0, scale: float = 1.0) -> pd.DataFrame:
    """A params.csv-like table (the columns ndm.reconstruct writes); random perturbations when ``rng``."""
    rows = []
    for surface in SURFACES:
        u = np.linspace(*U_RANGES[surface], N_U)
        jitter = (lambda size=N_U: rng.normal(0, 0.05, size)) if rng is not None else (lambda size=N_U: 0.0)
        s_a0 = scale * (a0 * (1.2 if surface == "lv_epi" else 1.0) + (rng.normal(0, 3) if rng is not None else 0.0))
        r1, r2, r3 = a1 + jitter(), a2 + jitter(), a3 + jitter()
        septal = 0.25 + jitter() if surface == "rv" else np.full(N_U, np.nan)
        exo, eyo = 2.0 * np.sin(u) + jitter(), -1.0 * np.cos(u) + jitter()
        centre = (0.0, 30.0, 5.0) if surface == "rv" else (0.0, -10.0, 10.0)
        quat = QUAT_RV if surface == "rv" else (1.0, 0.0, 0.0, 0.0)
        for i in range(N_U):
            row = {"surface": surface, "u_index": i, "u": u[i], "a0_mm": s_a0,
                   "a1": float(np.broadcast_to(r1, N_U)[i]), "a2": float(np.broadcast_to(r2, N_U)[i]),
                   "a3": float(np.broadcast_to(r3, N_U)[i]), "a1_septal": float(np.broadcast_to(septal, N_U)[i]),
                   "exo_mm": float(np.broadcast_to(exo, N_U)[i]), "eyo_mm": float(np.broadcast_to(eyo, N_U)[i])}
            row["a1p_mm"] = s_a0 * row["a1"] * math.cos(u[i])
            row["a2p_mm"] = s_a0 * row["a2"] * math.cos(u[i])
            row["a3p_mm"] = s_a0 * row["a3"] * math.sin(u[i])
            row["a1p_septal_mm"] = s_a0 * row["a1_septal"] * math.cos(u[i])
            row.update({f"centre_{a}_mm": c for a, c in zip("xyz", centre)})
            row.update({f"quat_{a}": q for a, q in zip("wxyz", quat)})
            rows.append(row)
    return pd.DataFrame(rows)


def write_cohort(root, tables: dict[tuple[str, str], pd.DataFrame]) -> list:
    paths = []
    for (subject, phase), table in tables.items():
        path = root / subject / phase / "params.csv"
        path.parent.mkdir(parents=True, exist_ok=True)
        table.to_csv(path, index=False)
        paths.append(path)
    return paths


def run_aggregate(tmp_path, tables):
    paths = write_cohort(tmp_path / "recon", tables)
    out = tmp_path / "atlas"
    atlas = aggregate(params_paths(paths), out / "parameters.csv", out / "atlas.csv", out / "contraction.csv")
    return atlas, out


def random_cohort(n: int, seed: int = 0, es_scale: float = 0.8) -> dict:
    rng = np.random.default_rng(seed)
    tables = {}
    for k in range(n):
        ed = params_table(rng)
        es = ed.copy()
        es[["a0_mm"]] *= es_scale  # every length shrinks by es_scale (a3' too)
        es[["exo_mm", "eyo_mm"]] += rng.normal(0, 0.1, (len(es), 2))
        tables[(f"sub-{k:03d}", "ED")], tables[(f"sub-{k:03d}", "ES")] = ed, es
    return tables


def test_atlas_equals_pandas_recomputation(tmp_path):
    atlas, out = run_aggregate(tmp_path, random_cohort(5))
    long = pd.read_csv(out / "parameters.csv")
    on_disk = pd.read_csv(out / "atlas.csv")
    assert list(long.columns) == list(LONG_COLUMNS)
    assert list(on_disk.columns) == list(ATLAS_COLUMNS)
    assert set(long["parameter"]) == {"a1p", "a2p", "a3p", "exo", "eyo", "a1p_septal"}
    assert set(long.loc[long["parameter"] == "a1p_septal", "surface"]) == {"rv"}
    expected = (long.groupby(["phase", "surface", "parameter", "u"])["value"]
                .agg(mean="mean", sd=lambda x: x.std(ddof=1), n="count").reset_index())
    merged = on_disk.merge(expected, on=["phase", "surface", "parameter", "u"], suffixes=("", "_pd"))
    assert len(merged) == len(on_disk) == len(expected) == 2 * (2 * 5 + 6) * N_U
    np.testing.assert_allclose(merged["mean"], merged["mean_pd"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(merged["sd"], merged["sd_pd"], rtol=0, atol=1e-9)
    assert (merged["n"] == 5).all() and (merged["n_pd"] == 5).all()
    # the long table's lengths are those of params.csv (a1p_mm etc.), within its rounding
    first = pd.read_csv(tmp_path / "recon/sub-000/ED/params.csv")
    mine = long[(long["subject"] == "sub-000") & (long["phase"] == "ED") & (long["parameter"] == "a1p")]
    np.testing.assert_allclose(mine["value"].to_numpy(), first["a1p_mm"].to_numpy(), atol=1e-9)


def test_constant_primitive_gives_analytic_radii(tmp_path):
    table = params_table(None, a0=40.0, a1=0.5, a2=0.5, a3=1.0)
    _, out = run_aggregate(tmp_path, {("s1", "ED"): table})
    long = pd.read_csv(out / "parameters.csv")
    for surface in ("lv_endo", "rv"):
        rows = long[(long["surface"] == surface)]
        get = lambda p: rows[rows["parameter"] == p].sort_values("u")  # noqa: E731
        u = get("a1p")["u"].to_numpy()
        np.testing.assert_allclose(get("a1p")["value"], 20.0 * np.cos(u), rtol=0, atol=1e-12)
        np.testing.assert_allclose(get("a2p")["value"], 20.0 * np.cos(u), rtol=0, atol=1e-12)
        np.testing.assert_allclose(get("a3p")["value"], 40.0 * np.sin(u), rtol=0, atol=1e-12)
        np.testing.assert_allclose(get("exo")["value"], 2.0 * np.sin(u), rtol=0, atol=1e-12)
    septal = long[long["parameter"] == "a1p_septal"].sort_values("u")
    np.testing.assert_allclose(septal["value"], 40 * 0.25 * np.cos(septal["u"]), atol=1e-12)


def test_one_subject_has_sd_zero_and_n_one(tmp_path):
    atlas, out = run_aggregate(tmp_path, {("only", "ED"): params_table(np.random.default_rng(1)),
                                          ("only", "ES"): params_table(np.random.default_rng(2))})
    on_disk = pd.read_csv(out / "atlas.csv")
    assert (on_disk["sd"] == 0).all() and (on_disk["n"] == 1).all()
    contraction = pd.read_csv(out / "contraction.csv")
    assert (contraction["sd"] == 0).all() and (contraction["n"] == 1).all()


def test_contraction_profile_of_uniform_shrinking(tmp_path):
    _, out = run_aggregate(tmp_path, random_cohort(4, es_scale=0.8))
    contraction = pd.read_csv(out / "contraction.csv")
    assert list(contraction.columns) == list(CONTRACTION_COLUMNS)
    assert set(contraction["parameter"]) == {"a1p", "a2p", "a1p_septal"}
    assert set(contraction.loc[contraction["parameter"] == "a1p_septal", "surface"]) == {"rv"}
    np.testing.assert_allclose(contraction["mean"], 0.8, atol=1e-9)
    np.testing.assert_allclose(contraction["sd"], 0.0, atol=1e-9)
    assert (contraction["n"] == 4).all()


def _png_size(path) -> tuple[int, int]:
    image = mpimg.imread(str(path))
    return image.shape[0], image.shape[1]


def test_figures_are_png_of_the_expected_size_and_a_pdf(tmp_path):
    atlas, out = run_aggregate(tmp_path, random_cohort(3))
    fig8(atlas, out / "fig8.png", out / "fig8.pdf")
    fig8_rv(atlas, out / "fig8_rv.png")
    for name in ("fig8.png", "fig8_rv.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert _png_size(out / name) == (600, 1400)
        image = mpimg.imread(str(out / name))
        assert image[..., :3].std() > 0.05  # not blank
    pdf = (out / "fig8.pdf").read_bytes()
    assert pdf.startswith(b"%PDF-") and b"%%EOF" in pdf[-64:] and b"/Type /Page" in pdf and len(pdf) > 10_000
    assert not list(out.glob(".*tmp*"))  # atomic writes leave no temporaries


def _expected_primitive(table: pd.DataFrame, surface: str, n_v: int) -> np.ndarray:
    rows = table[table["surface"] == surface].sort_values("u_index")
    t = lambda c: torch.tensor(rows[c].to_numpy(float), dtype=torch.float64)[None]  # noqa: E731
    params = PrimitiveParams(
        a0=torch.tensor([rows["a0_mm"].iloc[0]], dtype=torch.float64), a1=t("a1"), a2=t("a2"), a3=t("a3"),
        exo=t("exo_mm"), eyo=t("eyo_mm"),
        centre=torch.tensor([[rows[f"centre_{a}_mm"].iloc[0] for a in "xyz"]], dtype=torch.float64),
        quaternion=torch.tensor([[rows[f"quat_{a}"].iloc[0] for a in "wxyz"]], dtype=torch.float64),
        u_knots=torch.tensor(rows["u"].to_numpy(float), dtype=torch.float64),
        a1_septal=t("a1_septal") if surface == "rv" else None,
        septal_power=torch.tensor([float(rows["septal_power"].iloc[0])], dtype=torch.float64)
        if surface == "rv" and "septal_power" in rows else None)
    v = torch.arange(n_v, dtype=torch.float64) * (2 * math.pi / n_v)
    return superquadric_points(params, params.u_knots, v)[0].numpy()


def test_mean_mesh_of_identical_subjects_is_their_primitive(tmp_path):
    table = params_table(np.random.default_rng(3))
    tables = {(f"s{k}", p): table for k in range(3) for p in ("ED", "ES")}
    paths = write_cohort(tmp_path / "recon", tables)
    out = {p: tmp_path / f"mean_{p}.vtp" for p in ("ED", "ES")}
    combined = mean_shapes_from_files(paths, out, tmp_path / "mean_shape.png", n_v=20)
    written = pd.read_csv(paths[0])
    for phase, path in out.items():
        mesh = pv.read(str(path))
        assert {"surface"} <= set(mesh.point_data) and {"surface"} <= set(mesh.cell_data)
        for index, surface in enumerate(SURFACES):
            got = np.asarray(mesh.points)[np.asarray(mesh.point_data["surface"]) == index]
            expected = _expected_primitive(written, surface, 20)
            np.testing.assert_allclose(got, expected, rtol=0, atol=1e-6)
            n_faces = len(faces(surface, N_U, 20, U_RANGES[surface]))
            assert int((np.asarray(mesh.cell_data["surface"]) == index).sum()) == n_faces
        assert combined[phase].n_points == mesh.n_points
    # the LV surfaces close at the apex (one pole vertex), the RV at both ends
    counts = np.bincount(np.asarray(pv.read(str(out["ED"])).point_data["surface"]))
    assert list(counts) == [1 + (N_U - 1) * 20, 1 + (N_U - 1) * 20, 2 + (N_U - 2) * 20]
    assert _png_size(tmp_path / "mean_shape.png") == (700, 1400)


def test_the_mean_rv_keeps_its_tables_septal_power(tmp_path):
    """A table with the RV's septal power (2) gives a mean RV with that septum, not the half-ellipse of older
    tables without the column."""
    table = params_table(None, a0=40.0)
    table["septal_power"] = np.where(table["surface"] == "rv", 2.0, np.nan)
    rv = write_mean_shapes({"ED": [table, table]}, {"ED": tmp_path / "mean_ED.vtp"}, None, n_v=16)["ED"]
    got = np.asarray(rv.points)[np.asarray(rv.point_data["surface"]) == SURFACES.index("rv")]
    np.testing.assert_allclose(got, _expected_primitive(table, "rv", 16), atol=1e-9)
    legacy = _expected_primitive(table.drop(columns="septal_power"), "rv", 16)
    assert np.abs(got - legacy).max() > 0.1


def test_mean_shape_averages_parameters_and_pose(tmp_path):
    small, large = params_table(None, a0=30.0), params_table(None, a0=50.0)
    large[["centre_x_mm"]] = 4.0
    meshes = write_mean_shapes({"ED": [small, large]}, {"ED": tmp_path / "mean_ED.vtp"}, None, n_v=16)
    mean = params_table(None, a0=40.0)
    mean[["centre_x_mm"]] = 2.0
    reference = combined_mesh({s: pv.PolyData(_expected_primitive(mean, s, 16)) for s in SURFACES})
    np.testing.assert_allclose(meshes["ED"].points, reference.points, atol=1e-9)


def test_mean_quaternion_ignores_sign():
    q = np.array([[1.0, 0.0, 0.0, 0.0], [-1.0, 0.0, 0.0, 0.0], [math.cos(0.1), 0, 0, math.sin(0.1)],
                  [-math.cos(0.1), 0, 0, -math.sin(0.1)]])
    mean = mean_quaternion(q)
    np.testing.assert_allclose(mean, [math.cos(0.05), 0, 0, math.sin(0.05)], atol=2e-3)


def test_cross_cohort_table_and_figure(tmp_path):
    a, _ = run_aggregate(tmp_path / "a", random_cohort(3, seed=1))
    big = {k: t.assign(a0_mm=t["a0_mm"] * 1.3) for k, t in random_cohort(2, seed=2).items()}
    b, _ = run_aggregate(tmp_path / "b", big)
    stacked = stack_cohorts({"normal": tmp_path / "a/atlas/atlas.csv", "dilated": b})
    assert list(stacked.columns) == ["cohort", *ATLAS_COLUMNS]
    assert set(stacked["cohort"]) == {"normal", "dilated"}
    assert len(stacked) == len(a) + len(b)
    mid = lambda t: t[(t.phase == "ED") & (t.surface == "lv_endo") & (t.parameter == "a1p")]["mean"].max()  # noqa: E731
    assert mid(stacked[stacked.cohort == "dilated"]) > mid(stacked[stacked.cohort == "normal"])
    fig8_cohorts(stacked, tmp_path / "fig8_cohorts.png")
    assert _png_size(tmp_path / "fig8_cohorts.png") == (600, 1400)


def test_summary_names_rows_and_puts_truth_beside(tmp_path):
    _, out = run_aggregate(tmp_path, random_cohort(3, es_scale=0.8))
    truths = []
    for k in range(3):
        truth = {"subject": f"sub-{k:03d}", "population": "normal", "lvef_pct": 60.0, "rvef_pct": 55.0,
                 "phases": {"ED": {"lv_blood_pool_ml": 140.0, "rv_blood_pool_ml": 150.0, "wall_thickness_mm": 7.0,
                                   "apex_base_length_mm": 90.0},
                            "ES": {"lv_blood_pool_ml": 56.0, "rv_blood_pool_ml": 60.0, "wall_thickness_mm": 10.0,
                                   "apex_base_length_mm": 80.0}},
                 "parameters": {"phases": {"ED": {"radius": 26.0}, "ES": {"radius": 18.0}}}}
        path = tmp_path / f"sub-{k:03d}.json"
        path.write_text(json.dumps(truth))
        truths.append(path)
    text = write_summary(out / "parameters.csv", out / "atlas.csv", out / "contraction.csv", out / "summary.md",
                         "synthetic", "ndm", "all", truths)
    assert (out / "summary.md").read_text() == text
    assert "| ED | 3 |" in text and "| ES | 3 |" in text
    for word in ("apical", "mid", "basal", "Bending range", "generator truth", "140.0 ± 0.0", "26.0 ± 0.0"):
        assert word in text
    assert "0.800 ± 0.000" in text  # the uniform ES/ED ratio
    qc = tmp_path / "qc.csv"
    qc.write_text("subject,phase,status,reason,file\nsub-001,ED,ok,,a.nii.gz\nbad01,ED,rejected,mask is empty,b.nii.gz\n"
                  "odd01,ES,warning,degenerate affine in header,c.nii.gz\n")
    plain = write_summary(out / "parameters.csv", out / "atlas.csv", out / "contraction.csv",
                          out / "summary_plain.md", "sheet", "ndm", "all", [], qc)
    assert "no generator truth" in plain
    assert "1 ok, 1 warning, 1 rejected" in plain
    assert "| bad01 | ED | rejected | mask is empty |" in plain and "| odd01 | ES | warning |" in plain
    assert "sub-001 | ED | ok" not in plain


def test_groups_of_one_cohort_give_their_own_atlas_figure_and_differences(tmp_path):
    """Two constant-shape groups: dcm's primitive is normal's scaled by exactly 1.3 (ED) and contracts less
    (ES at 0.9 instead of 0.8), so every radius differs by +30 % and the contraction by +0.1."""
    tables = {}
    for k in range(4):
        group_scale, es_scale = (1.3, 0.9) if k % 2 else (1.0, 0.8)
        ed = params_table(scale=group_scale)
        es = ed.assign(a0_mm=ed["a0_mm"] * es_scale)
        tables[(f"sub-{k:03d}", "ED")], tables[(f"sub-{k:03d}", "ES")] = ed, es
    _, out = run_aggregate(tmp_path, tables)
    truths = [{"subject": f"sub-{k:03d}", "group": "dcm" if k % 2 else "normal"} for k in range(4)]
    paths = []
    for truth in truths:
        paths.append(tmp_path / f"{truth['subject']}.json")
        paths[-1].write_text(json.dumps(truth))
    long = pd.read_csv(out / "parameters.csv", dtype={"subject": str})
    groups = subject_groups(truths, long["subject"].unique(), "synthetic")
    assert groups == {"sub-000": "normal", "sub-001": "dcm", "sub-002": "normal", "sub-003": "dcm"}
    assert subject_groups([], ["a", "b"], "tof") == {"a": "tof", "b": "tof"}
    atlases = group_atlases(long, groups, order=("normal",))
    assert list(atlases) == ["normal", "dcm"]
    radius = {g: t[(t.phase == "ED") & (t.surface == "lv_endo") & (t.parameter == "a1p")]["mean"].to_numpy()
              for g, t in atlases.items()}
    np.testing.assert_allclose(radius["dcm"], 1.3 * radius["normal"], rtol=1e-9)
    assert set(atlases["dcm"]["n"]) == {2}
    fig8_groups(long, groups, tmp_path / "fig8_groups.png")
    assert _png_size(tmp_path / "fig8_groups.png") == (600, 1400)
    text = write_summary(out / "parameters.csv", out / "atlas.csv", out / "contraction.csv", out / "summary.md",
                         "synthetic", "ndm", "all", paths)
    assert "## Groups" in text and "| normal | 2 |" in text and "| dcm | 2 |" in text
    dcm = next(line for line in text.splitlines() if line.startswith("- **dcm**"))
    assert "LV mid radius ED (mm)" in dcm and "(+30 %)" in dcm
    assert "contraction ES/ED of the mid radius +0.100" in dcm
    single = write_summary(out / "parameters.csv", out / "atlas.csv", out / "contraction.csv", out / "one.md",
                           "sheet", "ndm", "all", [])
    assert "## Groups" not in single
