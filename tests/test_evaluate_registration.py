"""ED -> ES registration through the vertex correspondence: known answers."""

from __future__ import annotations

import numpy as np
import pytest
import pyvista as pv

from ndm.geometry import chamfer_mm, sample_surface
from ndm.evaluate.metrics import emd_mm
from ndm.evaluate.registration import REGISTRATION_EMD_POINTS, register_surface, warp_points
from ndm.io.mesh import triangles

N = 400


def ellipsoid(radii, resolution=40, centre=(0.0, 0.0, 0.0)) -> pv.PolyData:
    mesh = pv.Sphere(radius=1.0, theta_resolution=resolution, phi_resolution=resolution)
    mesh.points = mesh.points * np.asarray(radii) + np.asarray(centre)
    return mesh


def test_warp_moves_by_nearest_vertex_displacement():
    ed = np.array([[0.0, 0, 0], [10.0, 0, 0]])
    es = ed + np.array([[1.0, 0, 0], [0.0, 2.0, 0]])
    points = np.array([[0.5, 0, 0], [9.0, 1.0, 0]])
    warped, disp = warp_points(points, ed, es)
    assert np.allclose(warped, [[1.5, 0, 0], [9.0, 3.0, 0]])
    assert np.allclose(disp, [[1.0, 0, 0], [0.0, 2.0, 0]])
    warped, _ = warp_points(points, ed, es, residual=False)
    assert np.allclose(warped, es)


def test_vertex_count_mismatch_raises():
    with pytest.raises(ValueError, match="vertex count"):
        warp_points(np.zeros((2, 3)), np.zeros((5, 3)), np.zeros((4, 3)))


def test_static_reconstruction_leaves_ed_points():
    """ED and ES reconstructions identical: the warped set is the ED sample set, so CD(warped, ES) = CD(ED, ES)."""
    gt_ed, gt_es = ellipsoid([30, 30, 45]), ellipsoid([25, 25, 40])
    rec = ellipsoid([29, 31, 44], resolution=20)
    out = register_surface(gt_ed, gt_es, rec, rec.copy(), n_points=N, seed=3, return_points=True)
    ed_pts = sample_surface(*triangles(gt_ed), N, 3)[0]
    es_pts = sample_surface(*triangles(gt_es), N, 3)[0]
    assert np.array_equal(out["warped"], ed_pts)
    assert np.allclose(out["displacement"], 0.0)
    assert out["cd_mm"] == pytest.approx(chamfer_mm(ed_pts, es_pts))


def test_identical_phases_give_zero():
    gt = ellipsoid([30, 30, 45])
    rec = ellipsoid([29, 31, 44], resolution=20)
    out = register_surface(gt, gt.copy(), rec, rec.copy(), n_points=N, seed=0)
    assert out["cd_mm"] == pytest.approx(0.0, abs=1e-9)
    assert out["emd_1000_mm"] == pytest.approx(0.0, abs=1e-9)


def test_translation_is_recovered_exactly():
    """ES = ED translated by t (ground truth and reconstruction): the warp lands on the ES samples."""
    t = np.array([4.0, -3.0, 7.0])
    gt_ed = ellipsoid([30, 28, 45])
    gt_es = gt_ed.copy()
    gt_es.points = gt_es.points + t
    rec_ed = ellipsoid([31, 27, 43], resolution=16)
    rec_es = rec_ed.copy()
    rec_es.points = rec_es.points + t
    out = register_surface(gt_ed, gt_es, rec_ed, rec_es, n_points=N, seed=1)
    assert out["cd_mm"] == pytest.approx(0.0, abs=1e-6)
    assert out["emd_1000_mm"] == pytest.approx(0.0, abs=1e-6)
    assert out["p2f_mm"] == pytest.approx(0.0, abs=1e-6)
    # without the translation the distances are about |t|
    static = register_surface(gt_ed, gt_es, rec_ed, rec_ed.copy(), n_points=N, seed=1)
    assert static["emd_1000_mm"] == pytest.approx(np.linalg.norm(t), rel=0.05)


def test_emd_is_exact_on_the_first_samples():
    """The registration EMD is the exact EMD of the first 1,000 warped and ES samples, not of all of them."""
    gt_ed, gt_es = ellipsoid([30, 30, 45]), ellipsoid([26, 27, 40])
    rec = ellipsoid([29, 31, 44], resolution=20)
    n = REGISTRATION_EMD_POINTS + 300
    out = register_surface(gt_ed, gt_es, rec, rec.copy(), n_points=n, seed=2, return_points=True)
    m = REGISTRATION_EMD_POINTS
    assert out["emd_1000_mm"] == pytest.approx(emd_mm(out["warped"][:m], out["es"][:m]), rel=1e-12)
    assert out["emd_1000_mm"] != pytest.approx(emd_mm(out["warped"][-m:], out["es"][-m:]), rel=1e-6)
