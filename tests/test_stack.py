"""``ndm import-stack``: a SAX segmentation stack + a 4-chamber LAX slice as a scanner writes them.

The known answer is the analytic heart of ``tests/analytic.py``: its label function is sampled at the pixel
centres of an oblique 10 mm SAX stack and a 4-chamber slice (1.8 mm pixels), so every contour vertex, half-way
between two pixels of different labels, lies within half a pixel (0.9 mm) of the analytic surface it is
classified to, and Simpson's volume is the disc sum of the sampled ellipses.
"""

from __future__ import annotations

import json

import nibabel as nib
import numpy as np
import pandas as pd
import pytest

from analytic import analytic_heart
from conftest import require
from ndm.anatomy import SURFACES, LabelMap
from ndm.errors import InputError
from ndm.io.nifti import save_label_map
from ndm.io.points import COLUMNS
from ndm.io.stack import import_stack, simpson_volumes
from scans import (LAX_THICKNESS_MM, PIXEL_MM, SAX_HEIGHTS, SLICE_MM, UKBB, UKBB_DEMO, in_plane, write_flat_stack,
                   write_scan)

@pytest.fixture(scope="module")
def scan(tmp_path_factory):
    """The analytic heart and its imported stack: (heart, sax path, lax path, cloud, planes JSON)."""
    heart = analytic_heart("oblique")
    folder = tmp_path_factory.mktemp("scan")
    sax, lax = write_scan(heart, folder)
    cloud = import_stack(sax, [lax], UKBB, folder / "p.csv", folder / "p.planes.json")
    return heart, sax, lax, cloud, json.loads((folder / "p.planes.json").read_text())


def test_contours_lie_on_the_analytic_surfaces_within_half_a_pixel(scan):
    heart, _, _, cloud, _ = scan
    assert list(cloud.columns) == list(COLUMNS)
    for (surface, view), group in cloud.groupby(["surface", "view"]):
        distance = heart.distance(surface, group[["x", "y", "z"]].to_numpy(float))
        assert distance.max() <= PIXEL_MM / 2 + 1e-6, (surface, view, distance.max())
    assert set(cloud.groupby(["surface", "view"]).size().index) == {(s, v) for s in SURFACES for v in ("sax", "lax")}


def test_the_basal_rims_of_the_lax_slice_are_removed(scan):
    heart, _, _, cloud, _ = scan
    lax = cloud[(cloud["view"] == "lax") & (cloud["surface"] != "lv_endo")]
    height = heart.to_heart(lax[["x", "y", "z"]].to_numpy(float))[:, 2]
    assert height.max() < heart.base_z - PIXEL_MM / 2


def test_slices_without_a_structure_are_skipped(scan):
    _, _, _, cloud, layout = scan
    last = f"sax{len(SAX_HEIGHTS) - 1:02d}"
    assert layout["stack"]["skipped_slices"] == ["sax00", last]
    assert set(cloud["plane"]) == {p["name"] for p in layout["planes"]}
    assert set(cloud.loc[cloud["plane"] == "sax01", "surface"]) == {"lv_epi"}  # below the LV cavity's apex


def test_planes_follow_the_affines(scan):
    heart, sax, lax, _, layout = scan
    planes = {p["name"]: p for p in layout["planes"]}
    assert [p["view"] for p in layout["planes"]].count("lax") == 1 and "lax4ch" in planes
    sax_affine = nib.load(str(sax)).affine
    for k in range(1, len(SAX_HEIGHTS) - 1):
        plane = planes[f"sax{k:02d}"]
        assert np.allclose(plane["origin"], sax_affine[:3, 3] + k * sax_affine[:3, 2], atol=1e-4)
        assert abs(np.dot(plane["normal"], heart.long_axis)) == pytest.approx(1.0, abs=1e-6)
        assert np.allclose(plane["axis_u"], sax_affine[:3, 0] / PIXEL_MM, atol=1e-6)
    assert abs(np.dot(planes["lax4ch"]["normal"], heart.rotation[:, 0])) == pytest.approx(1.0, abs=1e-6)
    assert layout["stack"]["labels"].startswith("ukbb") and layout["stack"]["lax"] == [str(lax)]


def test_simpson_volume_is_the_disc_sum_of_the_analytic_ellipses(scan):
    heart, sax, _, _, layout = scan
    volumes = simpson_volumes(sax, UKBB)
    assert volumes == layout["stack"]["simpson"]
    assert volumes["slice_spacing_mm"] == pytest.approx(SLICE_MM) and volumes["pixel_area_mm2"] == pytest.approx(
        PIXEL_MM ** 2)

    def ellipse_mm2(ellipsoid, z):
        (a, b, c), cz = ellipsoid.radii, ellipsoid.centre[2]
        return np.pi * a * b * np.clip(1.0 - ((z - cz) / c) ** 2, 0.0, None) * (z <= heart.base_z)

    blood = ellipse_mm2(heart.lv_inner, SAX_HEIGHTS).sum() * SLICE_MM / 1000.0
    myocardium = (ellipse_mm2(heart.lv_outer, SAX_HEIGHTS).sum() * SLICE_MM / 1000.0) - blood
    assert volumes["lv_blood_pool_ml"] == pytest.approx(blood, rel=0.01)
    assert volumes["lv_myocardium_ml"] == pytest.approx(myocardium, rel=0.01)
    data = np.asanyarray(nib.load(str(sax)).dataobj)
    for name, value in UKBB.as_dict().items():  # exactly pixel count x pixel area x slice spacing
        assert volumes[f"{name}_ml"] == pytest.approx(np.count_nonzero(data == value) * PIXEL_MM ** 2 * SLICE_MM
                                                      / 1000.0, rel=1e-6)  # float32 header


def test_lax_numbers_of_their_own(tmp_path):
    heart = analytic_heart("oblique")
    sax, lax = write_scan(heart, tmp_path)
    image = nib.load(str(lax))
    data = np.asanyarray(image.dataobj)
    renumbered = tmp_path / "seg_la_4ch_acdc.nii.gz"
    save_label_map(renumbered, np.select([data == 1, data == 3], [3, 1], data), image.affine)
    want = import_stack(sax, [lax], UKBB, tmp_path / "a.csv", tmp_path / "a.json")
    got = import_stack(sax, [renumbered], UKBB, tmp_path / "b.csv", tmp_path / "b.json",
                       lax_labels=LabelMap.preset("acdc"))
    pd.testing.assert_frame_equal(want, got)
    with pytest.raises(InputError, match="no contour|lax-labels"):
        import_stack(sax, [renumbered], UKBB, tmp_path / "c.csv", tmp_path / "c.json",
                     lax_labels=LabelMap(7, 8, 9))


def test_zero_slice_spacing_is_rejected(tmp_path):
    write_flat_stack(tmp_path / "flat.nii.gz")
    with pytest.raises(InputError, match="on top of each other"):
        import_stack(tmp_path / "flat.nii.gz", [], UKBB, tmp_path / "p.csv", tmp_path / "p.json")
    assert not (tmp_path / "p.csv").exists()


def test_lax_slice_of_another_frame_is_rejected(tmp_path):
    sax, lax = write_scan(analytic_heart("oblique"), tmp_path, lax_frame_shift_mm=120.0)
    with pytest.raises(InputError, match=r"seg_la_4ch.nii.gz: its plane lies 1\d\d mm from the centre"):
        import_stack(sax, [lax], UKBB, tmp_path / "p.csv", tmp_path / "p.json")
    assert not (tmp_path / "p.csv").exists()


def test_missing_preset_numbers_name_the_file_and_the_presets_that_fit(tmp_path):
    sax, _ = write_scan(analytic_heart("oblique"), tmp_path)
    with pytest.raises(InputError) as err:
        import_stack(sax, [], LabelMap.preset("mmwhs"), tmp_path / "p.csv", tmp_path / "p.json")
    message = str(err.value)
    assert str(sax) in message and "lv_blood_pool=500" in message and "rv_blood_pool=600" in message
    assert "presets that fit: ukbb, mnms, acdc" in message


def test_swapped_lv_and_rv_warn_with_the_preset_to_use(tmp_path):
    sax, _ = write_scan(analytic_heart("oblique"), tmp_path)
    with pytest.warns(UserWarning, match=r"looks like UKBB numbering \(3 RV, 1 LV\): use --labels ukbb"):
        import_stack(sax, [], LabelMap.preset("acdc"), tmp_path / "p.csv", tmp_path / "p.json")


@pytest.mark.parametrize("kind, argv, words", [
    ("flat", "import-stack {flat} --labels ukbb --out {out}/p.csv", ("{flat}", "zero slice spacing")),
    ("far", "import-stack {sax} --lax {far} --labels ukbb --out {out}/p.csv", ("{far}", "mm from the centre")),
])
def test_cli_bad_stack_gives_one_line(tmp_path, ndm_cli, kind, argv, words):
    """The bad-input contract of tests/test_cli_bad_inputs.py for the two stacks it has no file for."""
    sax, far = write_scan(analytic_heart("oblique"), tmp_path, lax_frame_shift_mm=120.0)
    flat = write_flat_stack(tmp_path / "flat.nii.gz")
    places = {"flat": str(flat), "sax": str(sax), "far": str(far), "out": str(tmp_path / "out")}
    proc = ndm_cli(*[arg.format(**places) for arg in argv.split()])
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert proc.returncode == 2 and len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert lines[0].startswith("ndm import-stack: error:") and all(w.format(**places) in lines[0] for w in words)
    assert not (tmp_path / "out").exists()


@pytest.mark.real
@pytest.mark.parametrize("phase, lv_ml, myo_ml, rv_ml", [("ED", 165.6, 107.1, 203.1), ("ES", 61.1, 117.1, 77.7)])
def test_ukbb_demo_imports_with_the_published_volumes(tmp_path, phase, lv_ml, myo_ml, rv_ml):
    """ukbb-demo1/SOURCE.md: voxel-count volumes LV 165.6 / 61.1, myocardium 107.1 / 117.1, RV 203.1 / 77.7 mL."""
    sax, lax = UKBB_DEMO / f"seg_sa_{phase}.nii.gz", UKBB_DEMO / f"seg4_la_4ch_{phase}.nii.gz"
    require(sax.exists() and lax.exists(), f"real data folder {UKBB_DEMO} is absent")
    cloud = import_stack(sax, [lax], UKBB, tmp_path / "p.csv", tmp_path / "p.json")
    volumes = json.loads((tmp_path / "p.json").read_text())["stack"]["simpson"]
    for name, published in (("lv_blood_pool", lv_ml), ("lv_myocardium", myo_ml), ("rv_blood_pool", rv_ml)):
        assert volumes[f"{name}_ml"] == pytest.approx(published, abs=0.05)
    counts = cloud.groupby(["surface", "view"]).size()
    assert counts.min() >= 50 and len(counts) == 6, counts
    assert set(cloud.loc[cloud["view"] == "lax", "plane"]) == {"lax4ch"}
    sax_normal = next(np.array(p["normal"]) for p in json.loads((tmp_path / "p.json").read_text())["planes"]
                      if p["view"] == "sax")
    for _, group in cloud[cloud["view"] == "sax"].groupby("plane"):
        assert np.ptp(group[["x", "y", "z"]].to_numpy(float) @ sax_normal) < 1e-3  # each contour in its slice



# --- the generator's HR heart as a scanner would slice it ---------------------------------------------------------


def _voxel_faces(volume, inside: list[int], outside: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """The HR surface between structures as the label map draws it: every voxel face between a voxel of
    ``inside`` labels and its face neighbour of ``outside`` labels, as two triangles, world mm: ``(V, 3)``
    vertices and ``(F, 3)`` faces. Nearest-voxel sampling changes label exactly on these faces."""
    data = np.pad(volume.data, 1)
    inner, outer = np.isin(data, inside), np.isin(data, outside)
    vertices, faces = [], []
    for axis in range(3):
        u, v = (k for k in range(3) if k != axis)
        for sign in (-1, 1):
            ijk = np.argwhere(inner & np.roll(outer, -sign, axis=axis)).astype(float) - 1.0
            ijk[:, axis] += 0.5 * sign
            corners = np.repeat(ijk[:, None, :], 4, axis=1)
            corners[:, :, u] += [-0.5, 0.5, 0.5, -0.5]
            corners[:, :, v] += [-0.5, -0.5, 0.5, 0.5]
            first = 4 * np.arange(len(ijk))[:, None] + sum(len(x) for x in vertices)
            vertices.append(corners.reshape(-1, 3) @ volume.affine[:3, :3].T + volume.affine[:3, 3])
            faces += [first + [0, 1, 2], first + [0, 2, 3]]
    return np.vstack(vertices), np.vstack(faces)


@pytest.mark.parametrize("index, population, phase", [(0, "normal", "ED"), (2, "dilated", "ES")])
def test_a_generated_heart_sliced_as_scanned_gives_contours_on_its_hr_surfaces(tmp_path, index, population, phase):
    """Issue #15's known answer: a synthetic HR heart (ndm.prepare.synthetic) resampled (nearest voxel) into a
    10 mm SAX stack, normal to its long axis from below the apex to the base, and one 4-chamber slice, with the
    affines a scanner writes (1.8 mm pixels, oblique grids, slices stepping base -> apex): every contour point
    lies within half a pixel of the HR surface of its label, where the HR labels change. (A slice above the
    basal plane may jump a thin rim of blood at the LV opening and is not part of the claim.)"""
    from ndm.geometry import point_to_mesh_mm
    from ndm.io.nifti import LabelVolume
    from ndm.prepare.heart_axes import find_heart_axes, label_at
    from ndm.prepare.synthetic import generate_subject

    subject = generate_subject(index, 0, population, UKBB)
    hr = LabelVolume(subject.labels[phase], subject.affines[phase])
    axes = find_heart_axes(hr, UKBB)
    long_axis, septal = axes.long_axis, axes.rv_direction
    u, v = in_plane(20.0, septal, np.cross(long_axis, septal))

    def scanner(u, v, step, centre, shape):
        affine = np.eye(4)
        affine[:3, 0], affine[:3, 1], affine[:3, 2] = PIXEL_MM * u, PIXEL_MM * v, step
        affine[:3, 3] = centre - PIXEL_MM * ((shape[0] - 1) / 2 * u + (shape[1] - 1) / 2 * v)
        return affine

    def resample(affine, shape):
        ijk = np.indices(shape).reshape(3, -1).T.astype(float)
        return label_at(hr, ijk @ affine[:3, :3].T + affine[:3, 3]).reshape(shape)

    heights = np.arange(-5.0, axes.length_mm - 1.0, SLICE_MM)  # above the apex .. below the base centre
    sax_affine = scanner(u, v, -SLICE_MM * long_axis, axes.apex + heights[-1] * long_axis, (96, 96))
    lax_affine = scanner(long_axis, septal, LAX_THICKNESS_MM * np.cross(long_axis, septal),
                         0.5 * (axes.apex + axes.base_centre), (110, 110))
    sax, lax = tmp_path / "seg_sa.nii.gz", tmp_path / "seg_la_4ch.nii.gz"
    save_label_map(sax, resample(sax_affine, (96, 96, len(heights))), sax_affine)
    save_label_map(lax, resample(lax_affine, (110, 110, 1)), lax_affine)
    cloud = import_stack(sax, [lax], UKBB, tmp_path / "p.csv", tmp_path / "p.json")
    between = {"lv_endo": ([1], [2]), "lv_epi": ([2], [0, 3]), "rv": ([3], [0, 1, 2])}  # RULES, UK Biobank numbers
    for surface, (inside, outside) in between.items():
        vertices, faces = _voxel_faces(hr, inside, outside)
        for view in ("sax", "lax"):
            xyz = cloud.loc[(cloud["surface"] == surface) & (cloud["view"] == view), ["x", "y", "z"]].to_numpy(float)
            assert len(xyz) >= 100, (surface, view, len(xyz))
            distance = point_to_mesh_mm(xyz, vertices, faces)
            assert distance.max() <= PIXEL_MM / 2 + 1e-3, (surface, view, distance.max())
            assert distance.mean() < PIXEL_MM / 4, (surface, view, distance.mean())  # not all at the bound


def test_lax_views_given_name_the_planes_instead_of_the_file_name(tmp_path):
    """A sample sheet's ``lax_4ch`` column names the view of a file whose name does not (``la_ED.nii.gz``)."""
    sax, lax = write_scan(analytic_heart("oblique"), tmp_path)
    renamed = tmp_path / "la_ED.nii.gz"
    renamed.write_bytes(lax.read_bytes())
    guessed = import_stack(sax, [renamed], UKBB, tmp_path / "a.csv", tmp_path / "a.json")
    named = import_stack(sax, [renamed], UKBB, tmp_path / "b.csv", tmp_path / "b.json", lax_views=["4ch"])
    assert set(guessed.loc[guessed["view"] == "lax", "plane"]) == {"lax00"}
    assert set(named.loc[named["view"] == "lax", "plane"]) == {"lax4ch"}
    assert "lax4ch" in {p["name"] for p in json.loads((tmp_path / "b.json").read_text())["planes"]}
