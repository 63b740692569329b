"""Clinical indices: capped mesh volumes against analytic volumes, EF, SV, mass, sphericity, voxel counting."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import pyvista as pv

from ndm.anatomy import LabelMap
from ndm.evaluate.clinical import (
    boundary_loops,
    cap_mesh,
    capped_volume_ml,
    clinical_summary,
    clinical_table,
    ejection_fraction_pct,
    enclosed_volume_ml,
    indices_from_volumes,
    mesh_volumes,
    voxel_volumes,
)
from ndm.evaluate.sphericity import label_long_axis_mm, mesh_long_axis_mm, sphericity_index
from ndm.io.mesh import save_mesh, to_polydata, triangles
from ndm.io.nifti import LabelVolume

R = 20.0


def hemisphere(radius: float, n_theta: int = 120, n_phi: int = 240, centre=(0.0, 0.0, 0.0)) -> pv.PolyData:
    """UV hemisphere z >= 0 (pole on top), open at the equator, consistently wound."""
    theta = np.linspace(0.0, np.pi / 2, n_theta + 1)[1:]  # polar angle; the pole is vertex 0
    phi = np.linspace(0.0, 2 * np.pi, n_phi, endpoint=False)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    ring = np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], axis=-1).reshape(-1, 3)
    vertices = radius * np.vstack([[0.0, 0.0, 1.0], ring]) + np.asarray(centre)
    idx = 1 + np.arange(n_theta * n_phi).reshape(n_theta, n_phi)
    nxt = np.roll(idx, -1, axis=1)
    faces = [np.stack([np.zeros(n_phi, dtype=int), idx[0], nxt[0]], axis=1)]
    a, b, c, d = idx[:-1], nxt[:-1], idx[1:], nxt[1:]
    faces += [np.stack([a, c, d], axis=-1).reshape(-1, 3), np.stack([a, d, b], axis=-1).reshape(-1, 3)]
    return to_polydata(vertices, np.vstack(faces))


def test_hemisphere_cap_gives_half_sphere_volume():
    mesh = hemisphere(R)
    _, faces = triangles(mesh)
    loops = boundary_loops(faces)
    assert len(loops) == 1 and len(loops[0]) == 240   # the equator: n_phi = 240 vertices of hemisphere()
    expected = 2.0 / 3.0 * np.pi * R**3 / 1000.0
    assert capped_volume_ml(mesh) == pytest.approx(expected, rel=0.01)


def test_capped_hemisphere_is_closed_and_translation_invariant():
    v, f = triangles(hemisphere(R, 30, 60))
    cv, cf = cap_mesh(v, f)
    assert boundary_loops(cf) == []
    assert len(cv) == len(v) + 1
    moved = enclosed_volume_ml(cv + [500.0, -300.0, 200.0], cf)
    assert moved == pytest.approx(enclosed_volume_ml(cv, cf), rel=1e-9)


@pytest.mark.parametrize("cut", [0.0, 6.0, -8.0])
def test_sphere_cut_by_a_plane(cut):
    sphere = pv.Sphere(radius=R, theta_resolution=120, phi_resolution=120)
    part = sphere.clip(normal="z", origin=(0.0, 0.0, cut))  # keeps z <= cut
    assert part.points[:, 2].max() <= cut + 1e-6
    h = cut + R
    expected = np.pi * h * h * (3 * R - h) / 3.0 / 1000.0
    assert capped_volume_ml(part) == pytest.approx(expected, rel=0.01)


def test_closed_mesh_unchanged_and_volume():
    sphere = pv.Sphere(radius=R, theta_resolution=120, phi_resolution=120)
    v, f = triangles(sphere)
    cv, cf = cap_mesh(v, f)
    assert len(cv) == len(v) and len(cf) == len(f)
    assert capped_volume_ml(sphere) == pytest.approx(4 / 3 * np.pi * R**3 / 1000, rel=0.01)


def test_two_openings_both_capped():
    """A tube open at both ends (cylinder side only) caps to the cylinder's volume."""
    cyl = pv.Cylinder(radius=5.0, height=20.0, resolution=400, capping=False).triangulate()
    _, f = triangles(cyl)
    assert len(boundary_loops(f)) == 2
    assert capped_volume_ml(cyl) == pytest.approx(np.pi * 25 * 20 / 1000, rel=0.01)


def test_ejection_fraction_and_indices():
    assert ejection_fraction_pct(150.0, 60.0) == pytest.approx(100 * (150 - 60) / 150)   # EF = (EDV - ESV) / EDV
    assert np.isnan(ejection_fraction_pct(0.0, 10.0))
    ed = {"lv_blood_ml": 120.0, "lv_myo_ml": 100.0, "rv_blood_ml": 160.0}
    es = {"lv_blood_ml": 48.0, "lv_myo_ml": 101.0, "rv_blood_ml": 80.0}
    out = indices_from_volumes(ed, es)
    assert out["lv_ef_pct"] == pytest.approx(100 * (120 - 48) / 120)   # 60 %
    assert out["rv_ef_pct"] == pytest.approx(100 * (160 - 80) / 160)   # 50 %
    # LV mass = 1.05 g/mL (the myocardial density CMR uses for LV mass) x the ED myocardium, 100 mL
    assert out["lv_mass_g"] == pytest.approx(1.05 * 100.0)
    assert out["lv_esv_ml"] == 48.0 and out["rv_edv_ml"] == 160.0
    assert out["lv_sv_ml"] == pytest.approx(120 - 48) and out["rv_sv_ml"] == pytest.approx(160 - 80)   # EDV - ESV
    assert np.isnan(out["lv_sphericity_ed"])   # no lv_length_mm in these sets (e.g. an older volumes table)
    missing = indices_from_volumes(ed, None)
    assert np.isnan(missing["lv_esv_ml"]) and np.isnan(missing["lv_ef_pct"]) and missing["lv_edv_ml"] == 120.0
    assert np.isnan(missing["lv_sv_ml"]) and np.isnan(missing["lv_sphericity_es"])


def test_voxel_volumes_exact():
    data = np.zeros((10, 10, 10), dtype=np.int16)
    data[1:4, 1:4, 1:4] = 1          # 27 voxels
    data[5:9, 5:7, 2:3] = 2          # 8 voxels
    data[0, 0, :] = 4                # 10 voxels
    affine = np.diag([1.25, 1.25, 2.0, 1.0])  # 3.125 mm^3
    vol = voxel_volumes(LabelVolume(data, affine), LabelMap(lv_blood_pool=1, lv_myocardium=2, rv_blood_pool=4))
    volumes = {k: vol[k] for k in ("lv_blood_ml", "lv_myo_ml", "rv_blood_ml")}
    assert volumes == {"lv_blood_ml": 27 * 3.125 / 1000, "lv_myo_ml": 8 * 3.125 / 1000,
                       "rv_blood_ml": 10 * 3.125 / 1000}
    assert np.isfinite(vol["lv_length_mm"]) and vol["lv_length_mm"] > 0


def test_clinical_table_errors_and_summary():
    truth = pd.DataFrame([
        {"subject": "a", "phase": "ED", "lv_blood_ml": 100.0, "lv_myo_ml": 80.0, "rv_blood_ml": 120.0},
        {"subject": "a", "phase": "ES", "lv_blood_ml": 40.0, "lv_myo_ml": 80.0, "rv_blood_ml": 60.0},
    ])
    pred = truth.assign(method="m")
    pred.loc[pred["phase"] == "ED", "lv_blood_ml"] = 110.0
    table = clinical_table(pred, truth)
    row = table.iloc[0]
    assert row["error_lv_edv_ml"] == pytest.approx(110.0 - 100.0)   # predicted minus true ED blood pool
    assert row["truth_lv_ef_pct"] == pytest.approx(100 * (100 - 40) / 100)
    assert row["error_lv_ef_pct"] == pytest.approx(100 * (110 - 40) / 110 - 100 * (100 - 40) / 100)
    assert row["error_rv_edv_ml"] == 0.0
    summary = clinical_summary(table)
    assert summary.loc[0, "mae_lv_edv_ml"] == pytest.approx(abs(110.0 - 100.0))   # one subject: its |error|
    assert summary.loc[0, "n_subjects"] == 1


# ----------------------------------------------------------------------------------------------------
# stroke volume and sphericity: known answers
# ----------------------------------------------------------------------------------------------------
def _rotation(angles_deg=(25.0, -40.0, 70.0)) -> np.ndarray:
    """A fixed oblique rotation (x, then y, then z), so no test relies on the long axis being a coordinate axis."""
    ax, ay, az = np.radians(angles_deg)
    rx = np.array([[1, 0, 0], [0, np.cos(ax), -np.sin(ax)], [0, np.sin(ax), np.cos(ax)]])
    ry = np.array([[np.cos(ay), 0, np.sin(ay)], [0, 1, 0], [-np.sin(ay), 0, np.cos(ay)]])
    rz = np.array([[np.cos(az), -np.sin(az), 0], [np.sin(az), np.cos(az), 0], [0, 0, 1]])
    return rz @ ry @ rx


def ellipsoid(a: float, c: float, open_base: bool = False) -> pv.PolyData:
    """Prolate spheroid, semi-axes ``a, a`` (short) and ``c`` (long, along z), rotated obliquely and moved off
    the origin; with ``open_base`` only its lower half, open at the equator (an LV cavity with its basal ring)."""
    mesh = hemisphere(1.0, 100, 200) if open_base else pv.Sphere(radius=1.0, theta_resolution=200, phi_resolution=200)
    points = np.asarray(mesh.points) * [a, a, -c if open_base else c]   # the half one apex down, open at z = 0
    return to_polydata(points @ _rotation().T + [40.0, -25.0, 310.0], triangles(mesh)[1])


def test_sphericity_of_a_sphere_is_one():
    sphere = pv.Sphere(radius=R, theta_resolution=200, phi_resolution=200)
    length = mesh_long_axis_mm(*triangles(sphere))
    assert length == pytest.approx(2 * R, rel=1e-3)   # closed: extent along the principal axis = the diameter
    assert sphericity_index(capped_volume_ml(sphere), length) == pytest.approx(1.0, rel=0.01)


def test_sphericity_of_a_prolate_ellipsoid():
    a, c = 20.0, 40.0
    closed = ellipsoid(a, c)
    length = mesh_long_axis_mm(*triangles(closed))
    assert length == pytest.approx(2 * c, rel=1e-3)
    # (4/3 pi a^2 c) / (pi (2c)^3 / 6) = a^2 / c^2 = 0.25
    assert sphericity_index(capped_volume_ml(closed), length) == pytest.approx(a**2 / c**2, rel=0.01)


def test_sphericity_of_a_half_ellipsoid_cavity_open_at_its_base():
    a, c = 25.0, 50.0
    cavity = ellipsoid(a, c, open_base=True)
    assert len(boundary_loops(triangles(cavity)[1])) == 1   # the basal ring
    length = mesh_long_axis_mm(*triangles(cavity))
    assert length == pytest.approx(c, rel=1e-3)   # apex to the basal plane
    # (2/3 pi a^2 c) / (pi c^3 / 6) = 4 a^2 / c^2 = 1.0 for c = 2a
    assert sphericity_index(capped_volume_ml(cavity), length) == pytest.approx(4 * a**2 / c**2, rel=0.01)
    assert np.isnan(sphericity_index(float("nan"), length)) and np.isnan(sphericity_index(100.0, 0.0))


def _box_heart(affine: np.ndarray) -> LabelVolume:
    """A box LV along the 3rd axis: myocardium k 2..29 around a blood pool k 4..29 (open at k = 29, closed by
    myocardium at k = 2, 3: the apex), an RV beside it; labels 1/2/4, 2 mm along the 3rd axis."""
    data = np.zeros((30, 30, 34), np.int16)
    data[8:22, 8:22, 2:30] = 2
    data[11:19, 11:19, 4:30] = 1
    data[22:27, 8:22, 6:20] = 4
    return LabelVolume(data, affine)


@pytest.mark.parametrize("oblique", [False, True])
def test_label_map_long_axis_is_opening_centre_to_apex_voxel_face(oblique):
    spacing = np.diag([1.25, 1.25, 2.0])
    affine = np.eye(4)
    affine[:3, :3] = (_rotation() if oblique else np.eye(3)) @ spacing
    affine[:3, 3] = [-60.0, 20.0, 150.0]
    labels = LabelMap(lv_blood_pool=1, lv_myocardium=2, rv_blood_pool=4)
    # opening voxels at k = 29, lowest blood voxel k = 4: (29 - 4) x 2 mm between centres + half a 2 mm voxel
    assert label_long_axis_mm(_box_heart(affine), labels) == pytest.approx((29 - 4) * 2.0 + 1.0, abs=1e-6)


def test_label_map_long_axis_ignores_an_atrium_over_the_opening():
    """A left atrium (another label) on top of the basal opening is background for the long axis, as for
    every stage: the base is still found and L is the same as without it."""
    heart = _box_heart(np.diag([1.25, 1.25, 2.0, 1.0]))
    heart.data[8:22, 8:22, 30:33] = 420   # MM-WHS's LA number, over the whole top of the LV
    labels = LabelMap(lv_blood_pool=1, lv_myocardium=2, rv_blood_pool=4)
    assert label_long_axis_mm(heart, labels) == pytest.approx((29 - 4) * 2.0 + 1.0, abs=1e-6)


def test_stroke_volume_and_sphericity_from_mesh_folders(tmp_path):
    """ED and ES folders of spheres: SV = EDV - ESV of the analytic volumes, sphericity 1 in both phases."""
    radii = {"ED": {"lv_endo": 30.0, "lv_epi": 38.0, "rv": 34.0}, "ES": {"lv_endo": 22.0, "lv_epi": 32.0, "rv": 25.0}}
    volumes = {}
    for phase, by_surface in radii.items():
        for surface, radius in by_surface.items():
            save_mesh(tmp_path / phase / f"{surface}.vtp",
                      pv.Sphere(radius=radius, theta_resolution=160, phi_resolution=160))
        volumes[phase] = mesh_volumes(tmp_path / phase)
    out = indices_from_volumes(volumes["ED"], volumes["ES"])
    ball = lambda r: 4.0 / 3.0 * np.pi * r**3 / 1000.0   # noqa: E731 (mL of a radius in mm)
    assert out["lv_sv_ml"] == pytest.approx(ball(30.0) - ball(22.0), rel=0.01)
    assert out["rv_sv_ml"] == pytest.approx(ball(34.0) - ball(25.0), rel=0.01)
    assert out["lv_sv_ml"] == pytest.approx(out["lv_edv_ml"] - out["lv_esv_ml"], abs=1e-12)
    assert out["lv_sphericity_ed"] == pytest.approx(1.0, rel=0.01)
    assert out["lv_sphericity_es"] == pytest.approx(1.0, rel=0.01)
