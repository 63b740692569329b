"""Whole cycles (ndm.cycle, ndm.workflow.cycle): the volume curve of per-frame meshes, ED and ES found from it
whatever order the frames come in, the parameter functions over time, the cycle sheet and its planning."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest
import pyvista as pv

from conftest import REAL, require, run_snakemake, tiny_config, write_config
from ndm.anatomy import SURFACES
from ndm.cohorts import read_cycle_sheet
from ndm.cycle.analysis import analyse_cycle
from ndm.cycle.curve import cycle_phases, cyclic_frame_distance, frame_name, mid_row_series, volume_curve
from ndm.errors import InputError
from ndm.io.mesh import save_mesh
from ndm.workflow import WorkflowPlan

N_FRAMES = 12
ED_FRAME, ES_FRAME = 2, 7
N_U = 9


def lv_radius(frame: int) -> float:
    """A radius (mm) largest at ED_FRAME, smallest at ES_FRAME: piecewise linear over a cyclic frame index."""
    period = N_FRAMES
    down = (frame - ED_FRAME) % period
    systole = (ES_FRAME - ED_FRAME) % period
    fraction = down / systole if down <= systole else 1.0 - (down - systole) / (period - systole)
    return 30.0 - 10.0 * fraction


def sphere(radius: float) -> pv.PolyData:
    return pv.Sphere(radius=radius, theta_resolution=48, phi_resolution=48).triangulate()


def params_frame(a0: float) -> pd.DataFrame:
    """A constant-parameter params.csv table with scale ``a0`` (mm) on every surface."""
    rows = []
    for surface in SURFACES:
        for i, u in enumerate(np.linspace(-math.pi / 2, math.pi / 6, N_U)):
            rows.append({"surface": surface, "u_index": i, "u": u, "a0_mm": a0, "a1": 0.5, "a2": 0.4, "a3": 1.0,
                         "a1_septal": -0.3 if surface == "rv" else np.nan, "exo_mm": 0.0, "eyo_mm": 0.0})
    return pd.DataFrame(rows)


def write_frames(root, order: list[int]) -> dict[int, str]:
    """One reconstruction folder per frame (spheres: LV endo r, epi r + 8, RV 1.2 r), listed in ``order``."""
    dirs = {}
    for frame in order:
        r = lv_radius(frame)
        folder = root / frame_name(frame)
        for surface, radius in (("lv_endo", r), ("lv_epi", r + 8.0), ("rv", 1.2 * r)):
            save_mesh(folder / f"{surface}.vtp", sphere(radius))
        params_frame(2.0 * r).to_csv(folder / "params.csv", index=False)
        dirs[frame] = str(folder)
    return dirs


def test_phases_of_a_synthetic_curve_given_out_of_order():
    frames = np.random.default_rng(3).permutation(N_FRAMES)
    curve = pd.DataFrame({"frame": frames, "lv_blood_ml": [lv_radius(f) ** 3 for f in frames],
                          "lv_myo_ml": 50.0, "rv_blood_ml": [100.0 + f for f in frames]})
    phases = cycle_phases(curve)
    assert (phases["ed_frame"], phases["es_frame"], phases["n_frames"]) == (ED_FRAME, ES_FRAME, N_FRAMES)
    assert phases["lv_edv_ml"] == 30.0 ** 3 and phases["lv_esv_ml"] == 20.0 ** 3
    assert phases["lv_ef_pct"] == pytest.approx(100 * (1 - (20 / 30) ** 3))
    assert (phases["rv_edv_ml"], phases["rv_esv_ml"]) == (100.0 + ED_FRAME, 100.0 + ES_FRAME)
    assert (phases["rv_max_frame"], phases["rv_min_frame"]) == (N_FRAMES - 1, 0)
    with pytest.raises(ValueError, match="at least two frames"):
        cycle_phases(curve.iloc[:1])


def test_volume_curve_of_reordered_frames_is_in_time_order_with_the_mesh_volumes(tmp_path):
    order = [9, 0, 4, 11, 2, 7, 1, 10, 3, 8, 6, 5]
    curve = volume_curve(write_frames(tmp_path, order))
    assert curve["frame"].tolist() == list(range(N_FRAMES))
    exact = np.array([4 / 3 * math.pi * lv_radius(f) ** 3 / 1000 for f in range(N_FRAMES)])
    np.testing.assert_allclose(curve["lv_blood_ml"], exact, rtol=0.01)  # a 48 x 48 sphere is within 1 %
    np.testing.assert_allclose(curve["rv_blood_ml"], 1.2 ** 3 * curve["lv_blood_ml"], rtol=1e-6)
    phases = cycle_phases(curve)
    assert (phases["ed_frame"], phases["es_frame"]) == (ED_FRAME, ES_FRAME)


def test_analysis_writes_every_file_and_the_mid_row_series(tmp_path):
    dirs = write_frames(tmp_path / "recon", [5, 3, 0, 1, 2, 4, 6, 7, 8, 9, 10, 11])
    out = tmp_path / "cycle"
    files = {n: out / n for n in ("volumes.csv", "parameters.csv", "phases.json", "volumes.png", "parameters.png")}
    phases = analyse_cycle(dirs, *files.values(), title="c patient")
    assert all(p.stat().st_size > 0 for p in files.values())
    assert json.loads(files["phases.json"].read_text()) == phases
    assert (phases["ed_frame"], phases["es_frame"]) == (ED_FRAME, ES_FRAME)
    table = pd.read_csv(files["volumes.csv"])
    assert table["frame"].tolist() == list(range(N_FRAMES))
    # constant parameters: r(u) = a0 (a1 + a2) / 2 cos u at the mid row, a0 = 2 r(frame)
    parameters = pd.read_csv(files["parameters.csv"])
    series = mid_row_series(parameters)
    u = np.linspace(-math.pi / 2, math.pi / 6, N_U)
    s = (np.sin(u) - np.sin(u[0])) / (np.sin(u[-1]) - np.sin(u[0]))
    u_mid = u[np.argmin(np.abs(s - 0.5))]
    a0 = np.array([2.0 * lv_radius(f) for f in range(N_FRAMES)])
    np.testing.assert_allclose(series["lv_r_mid"], a0 * 0.45 * math.cos(u_mid), rtol=1e-9)
    np.testing.assert_allclose(series["lv_length"], a0 * (math.sin(u[-1]) - math.sin(u[0])), rtol=1e-9)
    np.testing.assert_allclose(series["rv_a1_septal_mid"], a0 * 0.3 * math.cos(u_mid), rtol=1e-9)
    np.testing.assert_allclose(table["lv_r_mid"], series["lv_r_mid"], rtol=1e-9)


def _cycle_sheet(tmp_path, rows: list[str]) -> str:
    path = tmp_path / "cycle.tsv"
    path.write_text("\n".join(["subject\tframe\tgp\tslices", *rows]) + "\n")
    return str(path)


def test_cycle_sheet_sorts_frames_and_resolves_paths(tmp_path):
    sheet = read_cycle_sheet(_cycle_sheet(tmp_path, ["p\t2\tgp/2.txt\ts.txt", "p\t0\tgp/0.txt\ts.txt",
                                                     "p\t1\t/abs/1.txt\ts.txt"]))
    assert sheet["frame"].tolist() == [0, 1, 2]
    assert sheet["gp"].tolist() == [str(tmp_path / "gp/0.txt"), "/abs/1.txt", str(tmp_path / "gp/2.txt")]


@pytest.mark.parametrize("rows, message", [
    (["p\t0\ta\tb", "p\t0\tc\tb"], "subject p frame 0 is listed twice; keep one row"),
    (["p\t0\ta\tb", "p\tED\tc\tb"], "frame 'ED' is not a non-negative integer"),
    (["p\t0\ta\tb", "q\t1\tc\tb", "q\t2\tc\tb"], "subject p has one frame"),
])
def test_bad_cycle_sheets_are_one_line_naming_the_file(tmp_path, rows, message):
    path = _cycle_sheet(tmp_path, rows)
    with pytest.raises(InputError, match=message) as err:
        read_cycle_sheet(path)
    assert str(err.value).startswith(path) and "\n" not in str(err.value)
    (tmp_path / "bad.tsv").write_text("subject\tgp\n")
    with pytest.raises(InputError, match="lacks column"):
        read_cycle_sheet(tmp_path / "bad.tsv")


def _config(tmp_path, cycle: dict) -> dict:
    (tmp_path / "contours.tsv").write_text("subject\tphase\tgp\tslices\tsplit\np1\tED\tgp0.txt\ts.txt\ttest\n")
    sheet = _cycle_sheet(tmp_path, [f"p1\t{f}\tgp{f}.txt\ts.txt" for f in (3, 0, 1, 2)])
    return {"seed": 0, "slicing": {"n_sax": 10, "lax_angles_deg": {}, "n_points": 400},
            "cohorts": {"syn": {"synthetic": {"n": 4}, "labels": {"lv_blood_pool": 1, "lv_myocardium": 2,
                                                                   "rv_blood_pool": 3}},
                        "clin": {"sheet": str(tmp_path / "contours.tsv"), "type": "contours"}},
            "models": {"ndm": {"cohorts": ["syn"]}},
            "reconstruct": {"refined": {"ndm_refined": {"model": "ndm", "steps": 5}}},
            "cycle": {**cycle, "sheets": {"clin": sheet}}}


def test_cycle_plan_imports_every_frame_and_reconstructs_them_with_one_model(tmp_path):
    plan = WorkflowPlan.from_config(_config(tmp_path, {"method": "ndm_refined"}))
    assert plan.cycle.subjects("clin") == ["p1"] and plan.cycle.subjects("syn") == []
    assert plan.cycle.frames("clin", "p1") == [0, 1, 2, 3]
    assert plan.cycle.import_files("clin", "p1", "002") == {"gp": str(tmp_path / "gp2.txt"),
                                                           "slices": str(tmp_path / "s.txt")}
    inputs = plan.cycle.recon_inputs("clin", "p1")
    assert inputs["points"][0] == "results/clin/cycle/p1/points/000/points.csv" and len(inputs["points"]) == 4
    assert inputs["model"] == "results/models/ndm/model.pt"
    assert plan.cycle.recon_dirs("clin", "p1")[-1] == "results/clin/cycle/p1/recon/ndm_refined/003"
    assert plan.cycle.recon_folder("clin", "p1") == "results/clin/cycle/p1/recon/ndm_refined"
    assert plan.cycle.runtime("clin", "p1") == 5 + 4
    assert plan.target_files("cycle") == [f"results/clin/cycle/p1/{n}" for n in
                                          ("volumes.csv", "volumes.png", "phases.json", "parameters.csv",
                                           "parameters.png")]
    assert plan.cohort_files("cycle", "syn") == []
    for stage in (plan.prepare, plan.recon, plan.atlas, plan.fidelity):  # the stages that read the QC table
        stage.outputs = lambda cohort: []
    assert plan.cohort_files("atlas", "clin") == plan.cohort_files("cycle", "clin")  # atlas includes the cycle


def test_cycle_config_errors_are_one_line(tmp_path):
    with pytest.raises(ValueError, match="^cycle.method 'nope' is neither under models: nor reconstruct.refined"):
        WorkflowPlan.from_config(_config(tmp_path, {"method": "nope"}))
    config = _config(tmp_path, {})
    config["cycle"]["sheets"] = {"syn": config["cycle"]["sheets"]["clin"]}
    with pytest.raises(ValueError, match="^cycle.sheets names cohort syn, which is not a contour cohort"):
        WorkflowPlan.from_config(config).cycle.subjects("syn")
    config["cycle"]["sheets"] = {"other": "x.tsv"}
    with pytest.raises(ValueError, match="^cycle.sheets names unknown cohort"):
        WorkflowPlan.from_config(config).target_files("cycle")


@pytest.mark.slow
@pytest.mark.real
def test_cycle_target_of_a_real_series_given_out_of_order(tmp_path):
    """The tiny config with bivme-patient1 as a contour cohort and four of its frames listed out of order:
    `snakemake cycle` imports each frame, reconstructs all four with one model and writes the curves in time
    order, with a log and a benchmark per job."""
    gp = REAL / "bivme-patient1" / "guidepoints"
    require(gp.is_dir(), f"real data folder {gp} is absent")
    config = tiny_config(4)
    config["evaluate"]["methods"] = ["ndm"]
    rows = [f"p1\tED\t{gp}/GPFile_000.txt\t{gp}/SliceInfoFile.txt\ttest"]
    (tmp_path / "bivme.tsv").write_text("subject\tphase\tgp\tslices\tsplit\n" + "\n".join(rows) + "\n")
    config["cohorts"]["bivme"] = {"sheet": str(tmp_path / "bivme.tsv"), "type": "contours"}
    frames = (9, 0, 20, 5)
    sheet = _cycle_sheet(tmp_path, [f"p1\t{f}\t{gp}/GPFile_{f:03d}.txt\t{gp}/SliceInfoFile.txt" for f in frames])
    config["cycle"] = {"sheets": {"bivme": sheet}}
    write_config(tmp_path, config)
    run_snakemake(tmp_path, "cycle")
    out = tmp_path / "results/bivme/cycle/p1"
    curve = pd.read_csv(out / "volumes.csv")
    assert curve["frame"].tolist() == sorted(frames) and (curve["lv_blood_ml"] > 0).all()
    phases = json.loads((out / "phases.json").read_text())
    assert phases["n_frames"] == 4
    assert phases["ed_frame"] == int(curve.loc[curve["lv_blood_ml"].idxmax(), "frame"])
    assert phases["es_frame"] == int(curve.loc[curve["lv_blood_ml"].idxmin(), "frame"])
    assert sorted(p.name for p in (out / "recon/ndm").iterdir() if p.is_dir()) == ["000", "005", "009", "020"]
    for rule, stem in (("cycle_import", "bivme/p1_009"), ("cycle_reconstruct", "bivme/p1_ndm"),
                       ("cycle_analysis", "bivme/p1")):
        assert (tmp_path / "logs" / rule / f"{stem}.log").exists()
        assert (tmp_path / "benchmarks" / rule / f"{stem}.tsv").exists()


def test_frames_are_counted_around_the_cycle():
    assert cyclic_frame_distance(24, 0, 25) == 1
    assert cyclic_frame_distance(10, 9, 25) == 1
    assert cyclic_frame_distance(7, 9, 25) == 2
    assert cyclic_frame_distance(0, 12, 25) == 12 and cyclic_frame_distance(0, 13, 25) == 12
    with pytest.raises(ValueError):
        cyclic_frame_distance(0, 1, 0)
