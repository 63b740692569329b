"""biv-me guide-point import: surface mapping, landmarks kept, slice planes from SliceInfoFile."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from conftest import REAL
from ndm.errors import InputError
from ndm.io.gp import import_gp
from ndm.prepare.normalise import long_axis_from_planes

GP_DIR = REAL / "bivme-patient1" / "guidepoints"
HEADER = "x\ty\tz\tcontour type\tframeID\tweight\ttime frame\n"


def _write_gp(path, rows):
    path.write_text(HEADER + "".join(f"{x}\t{y}\t{z}\t{t}\t{f}\t1.0\t0\n" for x, y, z, t, f in rows))


def test_mapping_and_landmarks_on_a_hand_made_file(tmp_path):
    rows = [(0, 0, 0, "SAX_LV_ENDOCARDIAL", 1), (1, 0, 0, "SAX_LV_EPICARDIAL", 1), (2, 0, 0, "SAX_RV_FREEWALL", 1),
            (3, 0, 0, "LAX_RV_SEPTUM", 7), (4, 0, 0, "LAX_RV_EPICARDIAL", 7), (5, 0, 0, "APEX_POINT", 7),
            (6, 0, 0, "MITRAL_VALVE", 7), (7, 0, 0, "RV_INSERT", 2)]
    _write_gp(tmp_path / "gp.txt", rows)
    points = import_gp(tmp_path / "gp.txt", None, tmp_path / "p.csv", out_landmarks=tmp_path / "l.csv")
    assert list(points["surface"]) == ["lv_endo", "lv_epi", "rv", "rv"]
    assert list(points["view"]) == ["sax", "sax", "sax", "lax"]
    assert list(points["plane"]) == ["slice01", "slice01", "slice01", "slice07"]
    landmarks = pd.read_csv(tmp_path / "l.csv")
    assert list(landmarks["type"]) == ["LAX_RV_EPICARDIAL", "APEX_POINT", "MITRAL_VALVE", "RV_INSERT"]


def test_nan_coordinates_and_missing_columns_are_rejected(tmp_path):
    _write_gp(tmp_path / "nan.txt", [("nan", 0, 0, "SAX_LV_ENDOCARDIAL", 1)])
    with pytest.raises(InputError, match="NaN"):
        import_gp(tmp_path / "nan.txt", None, tmp_path / "p.csv")
    (tmp_path / "cols.txt").write_text("x\ty\tz\n0\t0\t0\n")
    with pytest.raises(InputError, match="missing column"):
        import_gp(tmp_path / "cols.txt", None, tmp_path / "p.csv")
    assert not (tmp_path / "p.csv").exists()


@pytest.mark.real
def test_shipped_frame_keeps_every_point_of_the_file(tmp_path):
    gp = GP_DIR / "GPFile_000.txt"
    if not gp.exists():
        pytest.skip(f"{GP_DIR} is absent")
    raw = pd.read_csv(gp, sep="\t")
    counts = raw["contour type"].value_counts()
    points = import_gp(gp, GP_DIR / "SliceInfoFile.txt", tmp_path / "p.csv", tmp_path / "planes.json",
                       tmp_path / "l.csv")
    got = points.groupby(["view", "surface"]).size()
    assert got[("sax", "lv_endo")] == counts["SAX_LV_ENDOCARDIAL"]
    assert got[("lax", "lv_epi")] == counts["LAX_LV_EPICARDIAL"]
    assert got[("sax", "rv")] == counts["SAX_RV_FREEWALL"] + counts["SAX_RV_SEPTUM"]
    assert got[("lax", "rv")] == counts["LAX_RV_FREEWALL"] + counts["LAX_RV_SEPTUM"]
    assert len(points) + len(pd.read_csv(tmp_path / "l.csv")) == len(raw)
    import json

    planes = json.loads((tmp_path / "planes.json").read_text())
    normal = long_axis_from_planes(planes)
    sax = points[points["view"] == "sax"]
    for _, group in sax.groupby("plane"):
        xyz = group[["x", "y", "z"]].to_numpy(float)
        assert np.ptp(xyz @ normal) < 1.0  # every SAX contour lies in its slice plane
