"""Evaluation figures render (off-screen) for spheres, and an empty split gives a placeholder."""

from __future__ import annotations

import matplotlib.pyplot as plt
import pyvista as pv

from ndm.anatomy import SURFACES
from ndm.evaluate.figures import reconstruction_figure, registration_figure
from ndm.io.mesh import save_mesh


def _write(folder, radius, res=16):
    for k, surface in enumerate(SURFACES):
        mesh = pv.Sphere(radius=radius + 2 * k, theta_resolution=res, phi_resolution=res,
                         center=(30.0 * (k == 2), 0.0, 0.0))
        mesh.points[:, 2] *= 1.5
        save_mesh(folder / f"{surface}.vtp", mesh)
    return str(folder)


def test_figures(tmp_path):
    gt_ed, gt_es = _write(tmp_path / "gt" / "ED", 20), _write(tmp_path / "gt" / "ES", 16)
    rec_ed, rec_es = _write(tmp_path / "m" / "ED", 21, 12), _write(tmp_path / "m" / "ES", 17, 12)
    cases = [{"subject": "s", "phase": "ED", "gt_dir": gt_ed, "recon_dirs": {"m": rec_ed}},
             {"subject": "s", "phase": "ES", "gt_dir": gt_es, "recon_dirs": {"m": rec_es}}]
    reconstruction_figure(cases, ["m"], tmp_path / "fig6.png", title="t")
    assert plt.imread(tmp_path / "fig6.png").shape[1] > 300
    case = {"subject": "s", "gt_ed": gt_ed, "gt_es": gt_es, "recon_dirs": {"m": (rec_ed, rec_es)}}
    registration_figure(case, ["m"], tmp_path / "fig7.png", n_points=300)
    assert plt.imread(tmp_path / "fig7.png").shape[1] > 300


def test_empty_figures(tmp_path):
    reconstruction_figure([], ["m"], tmp_path / "a.png")
    registration_figure(None, ["m"], tmp_path / "b.png")
    assert (tmp_path / "a.png").exists() and (tmp_path / "b.png").exists()
