"""Stack inputs: Simpson's volumes of the segmentation beside the mesh volumes, one table of indices."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from ndm.anatomy import LabelMap
from ndm.evaluate.clinical import VOLUMES
from ndm.evaluate.simpson import SIMPSON_INDICES, simpson_table, stack_volumes, write_simpson_table
from ndm.io.nifti import LabelVolume

UKBB = LabelMap.preset("ukbb")
PIXEL_MM, SLICE_MM = 1.5, 8.0
VOXEL_ML = PIXEL_MM * PIXEL_MM * SLICE_MM / 1000.0


def _stack(blood: int, myo: int, rv: int) -> LabelVolume:
    """A 3-slice SAX stack holding exactly ``blood``, ``myo`` and ``rv`` pixels of labels 1, 2 and 3."""
    data = np.zeros((40, 40, 3), np.int16)
    flat = data.reshape(-1)   # a view: fill consecutive pixels
    flat[:blood] = 1
    flat[blood:blood + myo] = 2
    flat[blood + myo:blood + myo + rv] = 3
    return LabelVolume(data, np.diag([PIXEL_MM, PIXEL_MM, SLICE_MM, 1.0]))


STACKS = [{"subject": "s1", "phase": "ED", "sax": _stack(1000, 800, 1200), "labels": UKBB},
          {"subject": "s1", "phase": "ES", "sax": _stack(400, 820, 500), "labels": UKBB}]


def _mesh_volumes() -> pd.DataFrame:
    return pd.DataFrame([
        {"method": "ndm", "subject": "s1", "phase": "ED", "lv_blood_ml": 20.0, "lv_myo_ml": 15.0, "rv_blood_ml": 22.0,
         "lv_length_mm": 60.0},
        {"method": "ndm", "subject": "s1", "phase": "ES", "lv_blood_ml": 8.0, "lv_myo_ml": 15.5, "rv_blood_ml": 9.0,
         "lv_length_mm": 50.0}], columns=["method", "subject", "phase", *VOLUMES])


def test_stack_volumes_are_pixel_counts_times_pixel_area_times_spacing():
    table = stack_volumes(STACKS)
    assert list(table.columns) == ["subject", "phase", "lv_blood_ml", "lv_myo_ml", "rv_blood_ml"]
    ed = table.iloc[0]
    assert ed["lv_blood_ml"] == pytest.approx(1000 * VOXEL_ML)   # 1000 px x 2.25 mm^2 x 8 mm = 18 mL
    assert ed["lv_myo_ml"] == pytest.approx(800 * VOXEL_ML) and ed["rv_blood_ml"] == pytest.approx(1200 * VOXEL_ML)


def test_simpson_indices_side_by_side_with_the_mesh_ones(tmp_path):
    volumes_csv = tmp_path / "volumes.csv"
    _mesh_volumes().to_csv(volumes_csv, index=False)
    table = write_simpson_table([volumes_csv], STACKS, tmp_path / "tables" / "simpson.csv")
    assert pd.read_csv(tmp_path / "tables" / "simpson.csv").shape == table.shape
    row = table.iloc[0]
    assert list(table.columns[:5]) == ["method", "subject", "lv_edv_ml", "lv_edv_ml_simpson", "lv_edv_ml_diff"]
    assert "lv_sphericity_ed_simpson" not in table.columns and "lv_sv_ml_simpson" in table.columns
    assert row["lv_edv_ml"] == 20.0 and row["lv_edv_ml_simpson"] == pytest.approx(18.0)
    assert row["lv_edv_ml_diff"] == pytest.approx(2.0)
    assert row["lv_sv_ml_simpson"] == pytest.approx((1000 - 400) * VOXEL_ML)                # 10.8 mL
    assert row["lv_ef_pct_simpson"] == pytest.approx(100 * (1000 - 400) / 1000)             # 60 %
    assert row["rv_ef_pct_simpson"] == pytest.approx(100 * (1200 - 500) / 1200)
    assert row["lv_mass_g_simpson"] == pytest.approx(1.05 * 800 * VOXEL_ML)                  # ED myocardium
    assert all(f"{k}_diff" in table.columns for k in SIMPSON_INDICES)


def test_no_reconstruction_gives_an_empty_table_with_its_columns():
    table = simpson_table(pd.DataFrame(columns=["method", "subject", "phase", *VOLUMES]), stack_volumes(STACKS))
    assert table.empty and "rv_sv_ml_simpson" in table.columns
