"""Known-answer tests of the acquisition simulator (``ndm.prepare.acquisition``) and of applying a draw to a
label map (``slice_subject(..., protocol=...)``) and to meshes (``slice_meshes``)."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from analytic import analytic_heart
from ndm.anatomy import SURFACES
from ndm.geometry import point_to_mesh_mm
from ndm.io.mesh import triangles
from ndm.prepare.acquisition import (CLINICAL_PIXEL_MM, CLINICAL_SAX_TILT_SD_DEG, LAX_ANGLES_DEG, LAX_VIEWS, RVOT_TILT_DEG, Acquisition,
                                     AcquisitionProtocol, acquisition_seed, draw_acquisition)
from ndm.prepare.heart_axes import HeartAxes, find_heart_axes
from ndm.prepare.slicing import (acquisition_planes, place_planes, slice_cloud, slice_meshes, slice_subject,
                                 tilted_sax_axes)
from ndm.prepare.surfaces import extract_surfaces

N_POINTS = 500
#: acquisition_seed(0, "sub-000", "ED"), computed once with this implementation (SHA-256; see its docstring).
SEED_SUB000_ED = 8799585203742284664
CLEAN = {"noise_px": 0.0, "drop_slice": "none"}


@pytest.fixture(scope="module")
def heart():
    return analytic_heart("oblique")


@pytest.fixture(scope="module")
def axes(heart) -> HeartAxes:
    return find_heart_axes(heart.volume, heart.labels)


@pytest.fixture(scope="module")
def meshes(heart, axes):
    return extract_surfaces(heart.volume, heart.labels, axes)


def _xyz(cloud: pd.DataFrame) -> np.ndarray:
    return cloud[["x", "y", "z"]].to_numpy()


def _world_shift(plane, uv) -> np.ndarray:
    return uv[0] * plane.axis_u + uv[1] * plane.axis_v


def _per_stack_mean_shift(acquisition: Acquisition) -> float:
    """Mean in-plane shift magnitude (mm) over the acquired SAX slices of one draw."""
    return float(np.mean([np.hypot(*acquisition.shifts_mm[name]) for name in acquisition.sax_names
                          if name not in acquisition.dropped]))


def test_paper_protocol_gives_todays_cloud_byte_for_byte(heart, tmp_path):
    slice_subject(heart.volume, heart.labels, tmp_path / "today.csv", tmp_path / "today.json", N_POINTS, seed=4)
    slice_subject(heart.volume, heart.labels, tmp_path / "paper.csv", tmp_path / "paper.json", N_POINTS, seed=4,
                  protocol=AcquisitionProtocol("paper"))
    assert (tmp_path / "paper.csv").read_bytes() == (tmp_path / "today.csv").read_bytes()
    today, paper = (json.loads((tmp_path / f"{n}.json").read_text()) for n in ("today", "paper"))
    assert paper["planes"] == today["planes"] and "acquisition" not in today
    record = paper["acquisition"]
    assert record["sax_count"] == 10 and record["dropped"] == [] and record["lax_views"] == LAX_ANGLES_DEG
    assert record["pixel_mm"] is None and record["noise_sd_mm"] == 0.0 and record["shift_sd_mm"] == 0.0
    assert all(uv == [0.0, 0.0] for uv in record["shifts_mm"].values())


def test_same_seed_same_bytes_and_another_seed_another_cloud(heart, tmp_path):
    protocol = AcquisitionProtocol("clinical", lax_views=("lax4ch", "lax2ch"))
    for name, seed in (("a", 7), ("b", 7), ("c", 8)):
        slice_subject(heart.volume, heart.labels, tmp_path / f"{name}.csv", tmp_path / f"{name}.json", N_POINTS,
                      seed=seed, protocol=protocol)
    read = {name: ((tmp_path / f"{name}.csv").read_bytes(), (tmp_path / f"{name}.json").read_bytes()) for name in "abc"}
    assert read["a"] == read["b"]
    assert read["a"][0] != read["c"][0] and read["a"][1] != read["c"][1]


def test_drawn_shift_is_found_again_in_the_points(heart, axes, meshes):
    """Noise 0: every point of a slice is the unshifted contour point moved by exactly the drawn (u, v)."""
    acquisition = draw_acquisition(AcquisitionProtocol("clinical", lax_views=("lax4ch", "lax3ch"), **CLEAN),
                                   axes, seed=21)
    still = dataclasses.replace(acquisition, shifts_mm={name: (0.0, 0.0) for name in acquisition.shifts_mm})
    planes = acquisition_planes(axes, acquisition)
    by_name = {p.name: p for p in planes}
    pairs = [(slice_cloud(heart.volume, heart.labels, planes, N_POINTS, 3, axes=axes, acquisition=a)
              for a in (acquisition, still)),
             (slice_meshes(meshes, planes, a, N_POINTS, 3) for a in (acquisition, still))]
    for moved, unmoved in pairs:
        assert moved[["surface", "plane"]].equals(unmoved[["surface", "plane"]])
        delta = _xyz(moved) - _xyz(unmoved)
        for name, rows in moved.groupby("plane").groups.items():
            expected = _world_shift(by_name[name], acquisition.shifts_mm[name])
            assert np.linalg.norm(expected) > 0.0
            np.testing.assert_allclose(delta[rows], np.broadcast_to(expected, (len(rows), 3)), atol=1e-9)


@pytest.mark.parametrize("side", ["basal", "apical"])
def test_dropped_slice_is_absent_and_recorded(heart, tmp_path, side):
    cloud = slice_subject(heart.volume, heart.labels, tmp_path / "p.csv", tmp_path / "p.json", N_POINTS, seed=2,
                          protocol=AcquisitionProtocol("clinical", drop_slice=side, lax_views=()))
    record = json.loads((tmp_path / "p.json").read_text())
    planned = len(record["acquisition"]["sax_depths_mm"])
    gone = "sax00" if side == "basal" else f"sax{planned - 1:02d}"
    assert record["acquisition"]["dropped"] == [gone]
    assert gone not in set(cloud.plane) and gone not in {p["name"] for p in record["planes"]}
    assert set(cloud.plane) == {f"sax{k:02d}" for k in range(planned)} - {gone}
    assert record["acquisition"]["sax_count"] == planned - 1 == cloud.plane.nunique()


def test_sax_count_and_spacing_are_those_of_the_planes_json(heart, tmp_path):
    """The SAX planes' offsets along the stack's (tilted) normal, measured from the points (shift and noise are
    in-plane); the normal is the one the recorded tilt gives, at ``|tilt|`` from the LV long axis."""
    cloud = slice_subject(heart.volume, heart.labels, tmp_path / "p.csv", tmp_path / "p.json", N_POINTS, seed=5,
                          protocol=AcquisitionProtocol("clinical", drop_slice="none"))
    record = json.loads((tmp_path / "p.json").read_text())
    axes, acquisition = HeartAxes.from_dict(record["heart_axes"]), Acquisition.from_dict(record["acquisition"])
    assert acquisition.noise_sd_mm > 0 and acquisition.shift_sd_mm > 0 and np.hypot(*acquisition.sax_tilt_deg) > 1
    normal = tilted_sax_axes(axes, acquisition.sax_tilt_deg)[0]
    assert np.degrees(np.arccos(normal @ axes.long_axis)) == pytest.approx(np.hypot(*acquisition.sax_tilt_deg))
    for plane in record["planes"]:
        if plane["view"] == "sax":
            np.testing.assert_allclose(plane["normal"], normal, atol=1e-12)
    sax = cloud[cloud.view == "sax"]
    depth = sax.assign(depth=-(_xyz(sax) - axes.base_centre) @ normal).groupby("plane")["depth"]
    assert float(depth.std().max()) < 1e-6, "every point of a SAX slice lies in its plane"
    measured = depth.mean().sort_index().to_numpy()
    assert len(measured) == acquisition.sax_count == record["acquisition"]["sax_count"]
    assert 6 <= acquisition.sax_count <= 14 or measured[-1] + acquisition.sax_spacing_mm > axes.length_mm - 4.0
    np.testing.assert_allclose(np.diff(measured), acquisition.sax_spacing_mm, atol=1e-6)
    np.testing.assert_allclose(measured, acquisition.sax_depths_mm, atol=1e-6)
    assert 8.0 <= acquisition.sax_spacing_mm <= 10.0 and 2.0 <= measured[0] <= 5.0


def test_shift_and_stack_statistics_over_2000_draws():
    axes = HeartAxes(apex=np.zeros(3), base_centre=np.array([0.0, 0.0, 85.0]), long_axis=np.array([0.0, 0.0, 1.0]),
                     rv_direction=np.array([1.0, 0.0, 0.0]))
    draws = [draw_acquisition(AcquisitionProtocol("clinical"), axes, acquisition_seed(0, f"s{i}", "ED"))
             for i in range(2000)]
    means = np.array([_per_stack_mean_shift(a) for a in draws])
    assert means.mean() == pytest.approx(1.82, abs=0.15)
    assert (means > 3.4).mean() == pytest.approx(0.16, abs=0.05)
    assert means.std() == pytest.approx(1.60, abs=0.25)
    planned = np.array([len(a.sax_depths_mm) for a in draws])
    assert planned.min() == 6 and planned.max() <= 10, "6-14 drawn, at most 10 fit 85 mm at 8-10 mm"
    assert all(8.0 <= a.sax_spacing_mm <= 10.0 and a.sax_depths_mm[-1] <= 85.0 - 4.0 for a in draws)
    assert np.mean([bool(a.dropped) for a in draws]) == pytest.approx(0.14, abs=0.03)
    assert {len(a.lax_views) for a in draws} == set(range(5))
    assert np.mean(["rvot" in a.lax_views for a in draws]) == pytest.approx(0.5, abs=0.05)
    tilts = np.array([np.hypot(*a.sax_tilt_deg) for a in draws])
    assert tilts.mean() == pytest.approx(CLINICAL_SAX_TILT_SD_DEG * np.sqrt(np.pi / 2), abs=0.3)
    assert np.std([a.sax_tilt_deg for a in draws], axis=0) == pytest.approx([CLINICAL_SAX_TILT_SD_DEG] * 2, abs=0.4)
    pixels = np.array([a.pixel_mm for a in draws])
    assert CLINICAL_PIXEL_MM[0] <= pixels.min() and pixels.max() <= CLINICAL_PIXEL_MM[1]
    np.testing.assert_allclose([a.noise_sd_mm for a in draws], 0.5 * pixels)


def test_one_factor_override_leaves_the_other_draws_alone(axes):
    clinical = draw_acquisition(AcquisitionProtocol("clinical"), axes, seed=9)
    fine = draw_acquisition(AcquisitionProtocol("clinical", pixel_mm=1.0), axes, seed=9)
    assert dataclasses.replace(fine, protocol=clinical.protocol, pixel_mm=clinical.pixel_mm,
                               noise_sd_mm=clinical.noise_sd_mm) == clinical
    assert fine.pixel_mm == 1.0 and fine.noise_sd_mm == 0.5
    paper = draw_acquisition(AcquisitionProtocol("paper"), axes, seed=9)
    assert paper == dataclasses.replace(draw_acquisition(AcquisitionProtocol("paper"), axes, seed=10), seed=9)
    shifted = draw_acquisition(AcquisitionProtocol("paper", shift_sd_mm=2.0), axes, seed=9)
    assert shifted.sax_depths_mm == paper.sax_depths_mm and shifted.lax_views == paper.lax_views
    assert all(np.hypot(*uv) > 0 for uv in shifted.shifts_mm.values()) and shifted.pixel_mm is None
    few = draw_acquisition(AcquisitionProtocol("paper", sax_count=6, lax_views=("lax4ch",), drop_slice="apical"),
                           axes, seed=9)
    assert few.plane_names == ["sax00", "sax01", "sax02", "sax03", "sax04", "lax4ch"] and few.dropped == ("sax05",)
    np.testing.assert_allclose(np.diff(few.sax_depths_mm), few.sax_spacing_mm)
    assert [p.name for p in acquisition_planes(axes, paper)] == [p.name for p in place_planes(axes)]
    assert paper.sax_tilt_deg == (0.0, 0.0)
    untilted = draw_acquisition(AcquisitionProtocol("clinical", sax_tilt_sd_deg=0.0), axes, seed=9)
    assert dataclasses.replace(untilted, protocol=clinical.protocol, sax_tilt_deg=clinical.sax_tilt_deg) == clinical


def test_sax_tilt_leans_the_stack_towards_the_drawn_direction(axes):
    """A tilt of (a, 0) leans every SAX normal by exactly a degrees towards the RV direction, (0, b) by b
    towards long_axis x rv; the in-plane axes stay orthonormal and the planes still cross the long axis at
    their depths' stack, ``spacing`` apart along the normal; (0, 0) gives the LV's own axes exactly."""
    side = np.cross(axes.long_axis, axes.rv_direction)
    np.testing.assert_array_equal(tilted_sax_axes(axes), np.stack([axes.long_axis, axes.rv_direction, side]))
    for tilt, towards in (((12.0, 0.0), axes.rv_direction), ((0.0, -7.0), -side)):
        draw = dataclasses.replace(draw_acquisition(AcquisitionProtocol("paper"), axes, seed=0), sax_tilt_deg=tilt)
        sax = [p for p in acquisition_planes(axes, draw) if p.view == "sax"]
        angle = np.hypot(*tilt)
        for plane in sax:
            assert np.degrees(np.arccos(plane.normal @ axes.long_axis)) == pytest.approx(angle)
            assert plane.normal @ towards == pytest.approx(np.sin(np.radians(angle)))
            frame = np.stack([plane.normal, plane.axis_u, plane.axis_v])
            np.testing.assert_allclose(frame @ frame.T, np.eye(3), atol=1e-12)
            assert np.linalg.norm(np.cross(plane.origin - axes.base_centre, axes.long_axis)) < 1e-9
        offsets = np.array([(axes.base_centre - p.origin) @ p.normal for p in sax])
        np.testing.assert_allclose(offsets, draw.sax_depths_mm, atol=1e-9)


def test_slice_meshes_points_lie_on_the_meshes(axes, meshes):
    rv_centre = meshes["rv"].center_of_mass()
    clean = draw_acquisition(AcquisitionProtocol("clinical", lax_views=LAX_VIEWS, shift_sd_mm=0.0, **CLEAN),
                             axes, seed=4)
    noisy = dataclasses.replace(clean, noise_sd_mm=0.5 * clean.pixel_mm)
    planes = acquisition_planes(axes, clean, rv_centre)
    for acquisition, bound in ((clean, 0.5 * clean.pixel_mm + 0.05), (noisy, None)):
        cloud = slice_meshes(meshes, planes, acquisition, N_POINTS, seed=1)
        assert len(cloud) == N_POINTS and set(cloud.plane) == set(acquisition.plane_names)
        assert set(cloud.loc[cloud.plane == "rvot", "surface"]) >= {"rv", "lv_epi"}
        for surface in SURFACES:
            part = cloud[cloud.surface == surface]
            distance = point_to_mesh_mm(_xyz(part), *triangles(meshes[surface]))
            if bound is not None:
                assert distance.max() < bound, (surface, distance.max())
            else:
                assert 0.3 * noisy.noise_sd_mm < distance.mean() < 1.2 * noisy.noise_sd_mm, (surface, distance.mean())


def test_slice_meshes_agrees_with_slicing_the_mask(heart, axes, meshes):
    """The same draw sliced both ways: the same (plane, surface) groups with about the same quotas, and the
    mask's contour points on the meshes. Untilted: a tilted basal slice cuts the mask's smoothed basal rim,
    where a mask contour point can lie up to a millimetre from the meshes' open edge."""
    acquisition = draw_acquisition(AcquisitionProtocol("clinical", lax_views=("lax4ch", "lax2ch"), shift_sd_mm=0.0,
                                                       sax_tilt_sd_deg=0.0, **CLEAN), axes, seed=6)
    planes = acquisition_planes(axes, acquisition)
    from_mask = slice_cloud(heart.volume, heart.labels, planes, N_POINTS, 0, axes=axes, acquisition=acquisition)
    from_meshes = slice_meshes(meshes, planes, acquisition, N_POINTS, 0)
    counts = [c.groupby(["plane", "surface"]).size() for c in (from_mask, from_meshes)]
    assert counts[0].index.equals(counts[1].index)
    assert (counts[0] - counts[1]).abs().max() <= 2
    for surface in SURFACES:
        distance = point_to_mesh_mm(_xyz(from_mask[from_mask.surface == surface]), *triangles(meshes[surface]))
        assert distance.mean() < 0.1 and distance.max() < 0.5 * acquisition.pixel_mm, surface


def test_rvot_plane_through_the_rv_tilted_towards_the_lv(axes, meshes):
    acquisition = draw_acquisition(AcquisitionProtocol("paper", lax_views=("rvot",)), axes, seed=0)
    centre = meshes["rv"].center_of_mass()
    (rvot,) = [p for p in acquisition_planes(axes, acquisition, centre) if p.view == "lax"]
    np.testing.assert_allclose(rvot.origin, centre)
    np.testing.assert_allclose(rvot.axis_u, np.cross(axes.long_axis, axes.rv_direction), atol=1e-12)
    assert np.degrees(np.arccos(rvot.axis_v @ axes.long_axis)) == pytest.approx(RVOT_TILT_DEG)
    assert rvot.axis_v @ axes.rv_direction < 0, "the basal end leans towards the LV"
    with pytest.raises(ValueError, match="rv_centre"):
        acquisition_planes(axes, acquisition)


def test_acquisition_seed_is_stable_and_separates_subjects_phases_epochs():
    seed = acquisition_seed(0, "sub-000", "ED")
    assert seed == SEED_SUB000_ED and 0 <= seed < 2 ** 63
    others = {acquisition_seed(0, "sub-001", "ED"), acquisition_seed(0, "sub-000", "ES"),
              acquisition_seed(0, "sub-000", "ED", epoch=1), acquisition_seed(1, "sub-000", "ED")}
    assert len(others) == 4 and seed not in others
    code = "from ndm.prepare.acquisition import acquisition_seed; print(acquisition_seed(0, 'sub-000', 'ED'))"
    for hash_seed in ("1", "2"):
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                             env={**os.environ, "PYTHONHASHSEED": hash_seed})
        assert int(out.stdout) == seed


def test_protocol_and_acquisition_dicts(axes):
    with pytest.raises(ValueError, match=r"acquisition\.sax_spacing"):
        AcquisitionProtocol.from_dict({"name": "clinical", "sax_spacing": 8})
    for bad in ({"name": "scanner"}, {"sax_count": 1}, {"drop_slice": "middle"}, {"lax_views": ["lax5ch"]},
                {"lax_views": ["lax2ch", "lax2ch"]}, {"pixel_mm": 0.0}, {"shift_sd_mm": -1.0}, {"noise_px": 0.5},
                {"sax_tilt_sd_deg": -2.0}):
        with pytest.raises(ValueError):
            AcquisitionProtocol.from_dict(bad)
    protocol = AcquisitionProtocol.from_dict({"name": "clinical", "lax_views": ["rvot", "lax4ch"], "noise_px": 0.25})
    assert AcquisitionProtocol.from_dict(json.loads(json.dumps(protocol.to_dict()))) == protocol
    acquisition = draw_acquisition(protocol, axes, seed=3)
    assert Acquisition.from_dict(json.loads(json.dumps(acquisition.to_dict()))) == acquisition
    with pytest.raises(ValueError, match="sax_count"):
        Acquisition.from_dict({**acquisition.to_dict(), "sax_count": 99})
    written_before_tilt = {k: v for k, v in acquisition.to_dict().items() if k != "sax_tilt_deg"}
    assert Acquisition.from_dict(written_before_tilt).sax_tilt_deg == (0.0, 0.0)


def test_protocol_rejects_the_legacy_plane_settings(heart, tmp_path):
    with pytest.raises(ValueError, match="n_sax"):
        slice_subject(heart.volume, heart.labels, tmp_path / "p.csv", tmp_path / "p.json", N_POINTS, seed=0,
                      n_sax=8, protocol=AcquisitionProtocol("clinical"))
    assert not list(tmp_path.iterdir())
