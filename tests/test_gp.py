"""Guide-point import: surface mapping, landmarks kept, every spelling found in the wild, CVI42 names, the
biventricular epicardium's LV part, exact duplicates, and slice planes from the slice file."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from conftest import REAL, require
from ndm.errors import InputError
from ndm.geometry.distance import point_to_mesh_mm
from ndm.io.gp import CVI42_TYPES, import_gp, read_gp, read_slice_info, slice_views
from ndm.io.mesh import load_mesh, triangles
from ndm.prepare.normalise import long_axis_from_planes

HEADER = "x\ty\tz\tcontour type\tframeID\tweight\ttime frame\n"
CAP = REAL / "cap-tof-manual"
CAP_PATIENTS = ("CHD1055301", "CHD1614905", "CHD2528602", "CHD3537601", "CHD4473303", "CHD5413103")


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
    (tmp_path / "noslice.txt").write_text("x\ty\tz\tcontour type\tweight\ttime frame\n0\t0\t0\tSAX_RV_SEPTUM\t1.0\t0\n")
    with pytest.raises(InputError, match=r"missing column\(s\) frameID \(or sliceID\)"):  # not weight as the slice
        import_gp(tmp_path / "noslice.txt", None, tmp_path / "p.csv")
    assert not (tmp_path / "p.csv").exists()


# ------------------------------------------------------------------------------- spellings of one small file

#: Two parallel SAX slices (1, 2: normal +z) and one LAX slice (7: normal +x); positions mm.
SLICES = {1: ((-50.0, -50.0, 0.0), (1, 0, 0, 0, 1, 0)), 2: ((-50.0, -50.0, -10.0), (1, 0, 0, 0, 1, 0)),
          7: ((0.0, -50.0, 40.0), (0, 1, 0, 0, 0, -1))}
#: (x, y, z, biv-me type, CVI42 name, slice) of the small file.
POINTS = [(20, 0, 0, "SAX_LV_ENDOCARDIAL", "saendocardialContour", 1),
          (0, 20, 0, "SAX_LV_ENDOCARDIAL", "saendocardialContour", 1),
          (-28, 0, 0, "SAX_LV_EPICARDIAL", "saepicardialContour", 1),
          (40, 15, 0, "SAX_RV_FREEWALL", "RVFW", 1),
          (30, 5, -10, "SAX_RV_SEPTUM", "RVS", 2),
          (18, 0, -10, "SAX_LV_ENDOCARDIAL", "saendocardialContour", 2),
          (0, 10, -30, "LAX_LV_ENDOCARDIAL", "saendocardialContour", 7),
          (0, 30, -20, "LAX_RV_FREEWALL", "RVFW", 7),
          (0, 0, -60, "APEX_POINT", "LA_Apex_Point", 7),
          (0, 5, 30, "MITRAL_VALVE", "BP_point", 7)]


def _slice_line(sid: int, key: str) -> str:
    (px, py, pz), cosines = SLICES[sid]
    return (f"IM{sid}.dcm\t{key}\t{sid}\ttimeFrame\t1\tImagePositionPatient\t{px}\t{py}\t{pz}\t"
            f"ImageOrientationPatient\t{chr(9).join(map(str, cosines))}\tPixelSpacing\t1.5\t1.5\n")


def _slice_block(sid: int) -> str:
    """CAP's ``SliceInfo.txt`` record: eight lines."""
    (px, py, pz), cosines = SLICES[sid]
    return (f"SOPInstanceUID IM{sid}.dcm {'SA' if sid < 7 else 'LA'}\nSlice ID {sid}\nImagePositionPatient\n"
            f"{px} {py} {pz}\nImageOrientationPatient\n{' '.join(map(str, cosines))}\nPixel Spacing\n1.5 1.5\n")


@pytest.fixture
def slice_files(tmp_path):
    """The slice file in the three spellings: ``sliceID:`` lines, ``frameID:`` lines, CAP's blocks."""
    files = {"sliceID": tmp_path / "SliceInfoFile.txt", "frameID": tmp_path / "SliceInfoFile_ldt.txt",
             "blocks": tmp_path / "SliceInfo.txt"}
    files["sliceID"].write_text("".join(_slice_line(s, "sliceID: ") for s in SLICES))
    files["frameID"].write_text("".join(_slice_line(s, "frameID:") for s in SLICES))
    files["blocks"].write_text("".join(_slice_block(s) for s in SLICES))
    return files


def _spelling(kind: str) -> bytes:
    """The small file written as ``kind``."""
    if kind == "cvi42":
        return "".join(f"{x:.6f} {y:.6f} {z:.6f} {name} {s}\n" for x, y, z, _, name, s in POINTS).encode()
    header = {"frameID": HEADER, "sliceID": HEADER.replace("frameID", "sliceID"), "none": "",
              "spaces": "x \ty \tz \tcontour type \tframeID \tweight \ttime frame\n",
              "othernames": "X_mm\tY_mm\tZ_mm\tlabel\tslice\tw\tt\n"}[kind.split("-")[0]]
    body = "".join(f"{x}\t{y}\t{z}\t{t}\t{s}\t 1.0 \t 1.0\n" for x, y, z, t, _, s in POINTS)
    text = header + body
    if kind.endswith("crlf"):
        text = text.replace("\n", "\r\n")
    return (b"\xef\xbb\xbf" if kind.endswith("bom") else b"") + text.encode()


@pytest.mark.parametrize("kind", ["frameID", "sliceID", "spaces", "othernames", "none", "frameID-crlf", "sliceID-bom",
                                  "cvi42"])
@pytest.mark.parametrize("slice_spelling", ["sliceID", "frameID", "blocks"])
def test_every_spelling_gives_the_same_cloud(tmp_path, slice_files, kind, slice_spelling):
    (tmp_path / "gp.txt").write_bytes(_spelling(kind))
    points = import_gp(tmp_path / "gp.txt", slice_files[slice_spelling], tmp_path / "p.csv", tmp_path / "p.json",
                       tmp_path / "l.csv")
    assert list(points["surface"]) == ["lv_endo", "lv_endo", "lv_epi", "rv", "rv", "lv_endo", "lv_endo", "rv"]
    assert list(points["view"]) == ["sax"] * 6 + ["lax"] * 2
    assert np.allclose(points[["x", "y", "z"]], [p[:3] for p in POINTS[:8]])
    assert list(pd.read_csv(tmp_path / "l.csv")["type"]) == ["APEX_POINT", "MITRAL_VALVE"]
    planes = {p["name"]: p for p in json.loads((tmp_path / "p.json").read_text())["planes"]}
    assert sorted(planes) == ["slice01", "slice02", "slice07"] and planes["slice07"]["normal"] == [-1.0, 0.0, 0.0]


def test_slice_views_from_orientation(slice_files):
    assert slice_views(read_slice_info(slice_files["blocks"])) == {1: "sax", 2: "sax", 7: "lax"}


def test_cvi42_names_need_the_slice_file(tmp_path):
    (tmp_path / "gp.txt").write_bytes(_spelling("cvi42"))
    with pytest.raises(InputError, match=r"gp.txt: 8 contour point\(s\) without a SAX_/LAX_ view.*slice file"):
        import_gp(tmp_path / "gp.txt", None, tmp_path / "p.csv")


#: Every CVI42 export name, spelled as CVI42 writes it (GP_ED.txt of cap-tof-manual for the ones found there),
#: one point each: (x, y, z, name, slice, what ndm import-gp makes of it: a model surface or a landmark type,
#: and the view, from the slice's orientation). The epicardial contours lie nearer their slice's LV
#: endocardium than its RV free wall, so they are the LV part (lv_epi) of the biventricular epicardium.
CVI42_ROWS = [
    (20, 0, 0, "saendocardialContour", 1, "lv_endo", "sax"),
    (-28, 0, 0, "saepicardialContour", 1, "lv_epi", "sax"),
    (40, 15, 0, "RVFW", 1, "rv", "sax"),
    (36, 18, 0, "sarvendocardialContour", 1, "rv", "sax"),
    (46, 20, 0, "sarvepicardialContour", 1, "SAX_RV_EPICARDIAL", "sax"),
    (30, -12, 0, "RV_insert", 1, "RV_INSERT", "sax"),
    (18, 0, -10, "saendocardialOpenContour", 2, "lv_endo", "sax"),
    (-25, 0, -10, "saepicardialOpenContour", 2, "lv_epi", "sax"),
    (30, 5, -10, "RVS", 2, "rv", "sax"),
    (0, 10, -30, "laendocardialContour", 7, "lv_endo", "lax"),
    (0, -5, -35, "laepicardialContour", 7, "lv_epi", "lax"),
    (0, 30, -20, "larvendocardialContour", 7, "rv", "lax"),
    (0, 36, -22, "larvepicardialContour", 7, "LAX_RV_EPICARDIAL", "lax"),
    (0, 0, -60, "LA_Apex_Point", 7, "APEX_POINT", "lax"),
    (0, 5, 30, "BP_point", 7, "MITRAL_VALVE", "lax"),
    (0, 6, 31, "BP_points", 7, "MITRAL_VALVE", "lax"),
    (0, 25, 28, "Tricuspid_Valve", 7, "TRICUSPID_VALVE", "lax"),
    (0, -8, 33, "Aorta", 7, "AORTA_VALVE", "lax"),
    (0, 20, 38, "Pulmonary", 7, "PULMONARY_VALVE", "lax"),
    (0, 2, 50, "lalaContour", 7, "LAX_LA", "lax"),
    (0, 28, 45, "laraContour", 7, "LAX_RA", "lax"),
]


def test_every_cvi42_name_maps_to_its_surface_or_landmark(tmp_path, slice_files):
    """A hand-written CVI42 export (space-separated, no header, as GP_ED.txt) holding every CVI42 name once:
    each point lands on the surface or landmark type named here, with the view of its slice."""
    assert {row[3].lower() for row in CVI42_ROWS} == set(CVI42_TYPES)   # a new name needs a row here
    gp = tmp_path / "GP_ED.txt"
    gp.write_text("".join(f"{x:.6f} {y:.6f} {z:.6f} {name} {sid}\n" for x, y, z, name, sid, _, _ in CVI42_ROWS))
    points = import_gp(gp, slice_files["sliceID"], tmp_path / "p.csv", tmp_path / "p.json", tmp_path / "l.csv")
    landmarks = pd.read_csv(tmp_path / "l.csv")
    assert points.attrs["import"]["unknown_types"] == {} and points.attrs["import"]["duplicates_removed"] == 0
    assert len(points) + len(landmarks) == len(CVI42_ROWS)
    for x, y, z, name, sid, expected, view in CVI42_ROWS:
        on_surface, landmark = (t[np.isclose(t["x"], x) & np.isclose(t["y"], y) & np.isclose(t["z"], z)]
                                for t in (points, landmarks))
        got = on_surface["surface"] if expected in ("lv_endo", "lv_epi", "rv") else landmark["type"]
        table = on_surface if len(on_surface) else landmark
        assert list(got) == [expected] and list(table["view"]) == [view], name
        assert list(table["plane"]) == [f"slice{sid:02d}"], name


# --------------------------------------------------------------------- epicardium, duplicates, unknown types

def _ring(centre: tuple[float, float], radius: float, degrees: np.ndarray, z: float = 0.0) -> list[tuple]:
    return [(centre[0] + radius * np.cos(np.radians(a)), centre[1] + radius * np.sin(np.radians(a)), z)
            for a in degrees]


def test_biventricular_epicardium_keeps_its_lv_part(tmp_path):
    """One SAX slice: LV endocardium r = 20 mm at the origin, RV free wall r = 20 mm about (45, 0) on its far
    side; the biventricular epicardium runs round the LV (r = 28, 12 points away from the RV) and round the RV
    free wall (r = 23 about (45, 0), 7 points): exactly the 12 LV points become lv_epi."""
    lv_epi = _ring((0, 0), 28.0, np.linspace(60, 300, 12))
    rv_epi = _ring((45, 0), 23.0, np.linspace(-60, 60, 7))
    rows = ([(*p, "SAX_LV_ENDOCARDIAL", 1) for p in _ring((0, 0), 20.0, np.arange(0, 360, 30))]
            + [(*p, "SAX_RV_FREEWALL", 1) for p in _ring((45, 0), 20.0, np.linspace(-70, 70, 8))]
            + [(*p, "SAX_EPICARDIAL", 1) for p in lv_epi + rv_epi]
            + [(0, 0, -40, "LAX_EPICARDIAL", 7)])  # a slice without either contour: left unsplit
    _write_gp(tmp_path / "gp.txt", rows)
    points = import_gp(tmp_path / "gp.txt", None, tmp_path / "p.csv", tmp_path / "p.json", tmp_path / "l.csv")
    assert np.allclose(points.loc[points["surface"] == "lv_epi", ["x", "y", "z"]], lv_epi)
    landmarks = pd.read_csv(tmp_path / "l.csv")
    assert np.allclose(landmarks.loc[landmarks["type"] == "SAX_RV_EPICARDIAL", ["x", "y", "z"]], rv_epi)
    assert list(landmarks.loc[landmarks["type"] == "LAX_EPICARDIAL", "plane"]) == ["slice07"]
    report = json.loads((tmp_path / "p.json").read_text())["import"]
    assert report["epicardium"] == {"lv_part": 12, "rv_part": 7, "unsplit": 1} == points.attrs["import"]["epicardium"]


def test_exact_duplicates_are_removed_and_counted(tmp_path):
    rows = [(0, 0, 0, "SAX_LV_ENDOCARDIAL", 1), (1, 0, 0, "SAX_LV_EPICARDIAL", 1)] + [(2, 0, 0, "SAX_RV_SEPTUM", 1)] * 5
    rows += [(2, 0, 0, "SAX_RV_FREEWALL", 1), (2, 0, 0, "SAX_RV_SEPTUM", 2)]  # another type / slice: kept
    _write_gp(tmp_path / "gp.txt", rows)
    points = import_gp(tmp_path / "gp.txt", None, tmp_path / "p.csv", tmp_path / "p.json")
    assert len(points) == 5 and points.attrs["import"]["duplicates_removed"] == 4
    assert json.loads((tmp_path / "p.json").read_text())["import"]["rows"] == 9


def test_unknown_type_is_warned_by_name_and_kept(tmp_path):
    rows = [(0, 0, 0, "SAX_LV_ENDOCARDIAL", 1), (1, 0, 0, "SAX_LV_EPICARDIAL", 1), (2, 0, 0, "SAX_RV_FREEWALL", 1),
            (3, 0, 0, "SAX_LV_TRABECULAE", 1), (4, 0, 0, "SAX_LV_TRABECULAE", 1), (5, 0, 0, "papillary", 1)]
    _write_gp(tmp_path / "gp.txt", rows)
    with pytest.warns(UserWarning, match=r"3 point\(s\) of unknown contour type\(s\) SAX_LV_TRABECULAE \(2\), "
                                         r"papillary \(1\)"):
        import_gp(tmp_path / "gp.txt", None, tmp_path / "p.csv", tmp_path / "p.json", tmp_path / "l.csv")
    assert list(pd.read_csv(tmp_path / "l.csv")["type"]) == ["SAX_LV_TRABECULAE"] * 2 + ["papillary"]


def test_a_surface_without_points_is_an_error_naming_it(tmp_path):
    _write_gp(tmp_path / "gp.txt", [(0, 0, 0, "SAX_LV_ENDOCARDIAL", 1), (1, 0, 0, "MITRAL_VALVE", 1)])
    with pytest.raises(InputError, match=r"gp.txt: no points of lv_epi, rv \(contour types LV_EPICARDIAL; "):
        import_gp(tmp_path / "gp.txt", None, tmp_path / "p.csv")
    assert not (tmp_path / "p.csv").exists()


# --------------------------------------------------------------------------------------------- real files

@pytest.mark.real
def test_shipped_frame_keeps_every_distinct_point_of_the_file(tmp_path, real_gp):
    gp = real_gp / "GPFile_000.txt"
    raw = pd.read_csv(gp, sep="\t").drop_duplicates(subset=["x", "y", "z", "contour type", "frameID"])
    counts = raw["contour type"].value_counts()
    points = import_gp(gp, real_gp / "SliceInfoFile.txt", tmp_path / "p.csv", tmp_path / "planes.json",
                       tmp_path / "l.csv")
    got = points.groupby(["view", "surface"]).size()
    assert got[("sax", "lv_endo")] == counts["SAX_LV_ENDOCARDIAL"]
    assert got[("lax", "lv_epi")] == counts["LAX_LV_EPICARDIAL"]
    assert got[("sax", "rv")] == counts["SAX_RV_FREEWALL"] + counts["SAX_RV_SEPTUM"]
    assert got[("lax", "rv")] == counts["LAX_RV_FREEWALL"] + counts["LAX_RV_SEPTUM"]
    assert len(points) + len(pd.read_csv(tmp_path / "l.csv")) == len(raw)
    assert points.attrs["import"]["duplicates_removed"] == 89 and points.attrs["import"]["unknown_types"] == {}
    planes = json.loads((tmp_path / "planes.json").read_text())
    normal = long_axis_from_planes(planes)
    sax = points[points["view"] == "sax"]
    for _, group in sax.groupby("plane"):
        xyz = group[["x", "y", "z"]].to_numpy(float)
        assert np.ptp(xyz @ normal) < 1.0  # every SAX contour lies in its slice plane


@pytest.fixture
def cap() -> object:
    """../shared/data/real/cap-tof-manual (six patients, ED and ES, see its SOURCE.md)."""
    require(all((CAP / p / "GP_ED.txt").exists() for p in CAP_PATIENTS), f"real data folder {CAP} is absent")
    return CAP


@pytest.mark.real
@pytest.mark.parametrize("patient", CAP_PATIENTS)
@pytest.mark.parametrize("phase", ["ED", "ES"])
def test_cap_tof_imports_in_every_spelling(cap, patient, phase):
    """Both GP spellings (``sliceID`` and ``frameID`` headers), the CVI42 export of the same contours, and
    the three slice files. The CVI42 names give exactly the biv-me-named ``frameID`` export, whose slice
    views come from the slice orientations here; 10-45 % of the rows are exact duplicates; the LV part of the
    biventricular epicardium lies within 5 mm of the peer's LV epicardium, the RV part 15 mm or more away."""
    folder = cap / patient
    peer = triangles(load_mesh(folder / "peer-bivme" / phase / "lv_epi_lvpart.vtp"))
    spellings = {gp: read_gp(folder / gp, folder / "SliceInfoFile.txt")
                 for gp in (f"GPFile{phase}_ldt.txt", f"GP_{phase}_ldt.txt", f"GP_{phase}.txt")}
    pd.testing.assert_frame_equal(spellings[f"GP_{phase}.txt"].points, spellings[f"GP_{phase}_ldt.txt"].points)
    for result in spellings.values():
        report = result.report
        assert 0.1 <= report["duplicates_removed"] / report["rows"] <= 0.45 and report["unknown_types"] == {}
        assert report["epicardium"]["lv_part"] > 200 and report["epicardium"]["rv_part"] > 200
        lv_part = result.points.loc[result.points["surface"] == "lv_epi", ["x", "y", "z"]].to_numpy(float)
        rv_part = result.landmarks.loc[result.landmarks["type"].str.endswith("_RV_EPICARDIAL"), ["x", "y", "z"]]
        assert point_to_mesh_mm(lv_part, *peer).mean() < 5.0
        assert point_to_mesh_mm(rv_part.to_numpy(float), *peer).mean() > 15.0
    slices = [read_slice_info(folder / name) for name in ("SliceInfoFile.txt", "SliceInfo.txt",
                                                          "SliceInfoFile_ldt.txt")]
    assert all(s.keys() == slices[0].keys() for s in slices)
    assert all(np.allclose(s[k].normal, slices[0][k].normal, atol=2e-3) for s in slices for k in s)
    assert slice_views(slices[0]) == _tagged_views(folder / "SliceInfo.txt")


def _tagged_views(path) -> dict[int, str]:
    """The ``SA`` / ``LA`` tag of each slice of CAP's ``SliceInfo.txt`` (``SOPInstanceUID NAME SA``, then
    ``Slice ID N``)."""
    lines = path.read_text().splitlines()
    return {int(lines[i + 1].split()[-1]): {"SA": "sax", "LA": "lax"}[line.split()[2]]
            for i, line in enumerate(lines) if line.startswith("SOPInstanceUID")}
