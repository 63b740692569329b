"""The robustness study's levels, table and figure, on per-subject rows whose means are known."""

from __future__ import annotations

import json

import matplotlib.image as mpimg
import numpy as np
import pandas as pd
import pytest
import pyvista as pv

from ndm.anatomy import SURFACES
from ndm.evaluate.robustness import (ROBUSTNESS_METRICS, default_levels, method_rows, robustness_figure,
                                     robustness_table, slice_level, subject_distances)
from ndm.io.mesh import save_mesh
from ndm.methods import fit_runner
from ndm.prepare.acquisition import AcquisitionProtocol
from ndm.prepare.ground_truth import write_ground_truth
from ndm.prepare.synthetic import DEFAULT_LABELS, generate_subject, write_subject


def test_levels_vary_one_factor_at_the_paper_protocol():
    levels = default_levels()
    by_factor = {}
    for level in levels:
        by_factor.setdefault(level.factor, []).append(level.level)
        AcquisitionProtocol.from_dict(dict(level.protocol))  # every level is a valid protocol
    assert by_factor == {"sax_count": ["13", "10", "8", "6", "4"], "shift_sd_mm": ["0", "1", "2", "4"],
                         "missing_basal": ["no", "yes"], "lax_views": ["3", "1", "0"],
                         "noise_px": ["0", "0.5", "1"], "sax_tilt_sd_deg": ["0", "8", "16"],
                         "clinical": ["drawn"]}
    for level in levels:
        others = {k for k in level.protocol if k != "name"} - {"pixel_mm"}
        assert len(others) <= 1 and (level.protocol["name"] == "paper") != (level.factor == "clinical")
    assert len({lv.name for lv in levels}) == len(levels) and all("." not in lv.name for lv in levels)


def _rows() -> pd.DataFrame:
    """Two methods, two levels of one factor, 3 subjects, ED: CD = 1 + level + subject index (mean: + 1)."""
    rows = []
    for method, offset in (("ndm", 0.0), ("template", 0.5)):
        for level in ("0", "2"):
            for k in range(3):
                value = 1.0 + float(level) + k + offset
                rows.append({"method": method, "factor": "shift_sd_mm", "level": level, "subject": f"s{k}",
                             "phase": "ED", "cd_mm": value, "p2f_mm": value / 2, "hd95_mm": value * 2})
    return pd.DataFrame(rows)


def test_table_means_and_sds_over_subjects():
    levels = [lv for lv in default_levels() if lv.factor == "shift_sd_mm" and lv.level in ("0", "2")]
    table = robustness_table(_rows(), levels)
    assert list(table.columns[:5]) == ["method", "factor", "level", "phase", "n_subjects"]
    assert set(ROBUSTNESS_METRICS) | {f"{m}_sd" for m in ROBUSTNESS_METRICS} <= set(table.columns)
    row = table[(table.method == "template") & (table.level == "2")].iloc[0]
    assert row["cd_mm"] == pytest.approx(1 + 2 + 1 + 0.5) and row["cd_mm_sd"] == pytest.approx(1.0)
    assert row["p2f_mm"] == pytest.approx(4.5 / 2) and row["hd95_mm"] == pytest.approx(9.0)
    assert row["n_subjects"] == 3
    assert list(table["method"]) == ["ndm", "ndm", "template", "template"]
    assert list(table["level"]) == ["0", "2", "0", "2"]


def test_figure_has_one_panel_per_factor(tmp_path):
    levels = default_levels()
    rows = _rows()
    table = robustness_table(rows, levels)
    robustness_figure(table, levels, tmp_path / "robustness.png")
    image = mpimg.imread(tmp_path / "robustness.png")
    n_factors = len({lv.factor for lv in levels})
    height, width = image.shape[:2]
    assert width == pytest.approx(3.2 * n_factors * 110, abs=2) and height == pytest.approx(3.4 * 110, abs=2)
    assert image[..., :3].std() > 0.05  # drawn, not blank


def test_subject_distances_of_concentric_spheres(tmp_path):
    for folder, radius in (("pred", 31.0), ("gt", 30.0)):
        for surface in SURFACES:
            save_mesh(tmp_path / folder / f"{surface}.vtp", pv.Icosphere(radius=radius, nsub=4))
    d = subject_distances(tmp_path / "pred", tmp_path / "gt", n_points=1000, seed=0)
    assert d["p2f_mm"] == pytest.approx(1.0, rel=0.02)
    assert d["cd_mm"] >= 1.0 and d["hd95_mm"] >= d["cd_mm"]
    assert np.isfinite(list(d.values())).all()


def test_slice_levels_and_measure_a_method(tmp_path):
    """Two levels of one subject: each records its draw; a method's rows measure what it reconstructed."""
    write_subject(generate_subject(0, 0), tmp_path / "data")
    mask = tmp_path / "data" / "masks" / "sub-000_ED.nii.gz"
    gt = tmp_path / "gt"
    write_ground_truth(mask, DEFAULT_LABELS, gt)
    levels = [lv for lv in default_levels() if lv.name in ("shift_sd_mm-2", "lax_views-0")]
    cases = [{"subject": "sub-000", "phase": "ED", "mask": str(mask), "gt_dir": str(gt)}]
    dirs = {}
    for level in levels:
        dirs[level.name] = str(tmp_path / level.name)
        slice_level(level, cases, DEFAULT_LABELS, n_points=400, seed=0, out_dir=dirs[level.name])
    shifted = json.loads((tmp_path / "shift_sd_mm-2" / "sub-000" / "ED" / "planes.json").read_text())
    assert shifted["acquisition"]["shift_sd_mm"] == 2.0 and shifted["acquisition"]["protocol"]["name"] == "paper"
    no_lax = pd.read_csv(tmp_path / "lax_views-0" / "sub-000" / "ED" / "points.csv")
    assert set(no_lax["view"]) == {"sax"}
    rows = method_rows(fit_runner({}, {"steps_per_stage": 2, "resolution": [10, 20]}, 0.85), "fit", levels, cases,
                       dirs, n_points=500, seed=0, work_dir=tmp_path / "recon")
    assert list(rows[["factor", "level"]].itertuples(index=False, name=None)) == [("shift_sd_mm", "2"),
                                                                                  ("lax_views", "0")]
    again = subject_distances(tmp_path / "recon" / "lax_views-0" / "sub-000" / "ED", gt, 500, 0)
    assert rows.iloc[1]["cd_mm"] == pytest.approx(again["cd_mm"]) and 0 < again["cd_mm"] < 20
