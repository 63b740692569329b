"""QC pictures: one reused render window draws each picture as a window of its own would."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
import pyvista as pv
from matplotlib import pyplot as plt

from ndm.anatomy import SURFACES
from ndm.io.mesh import save_mesh
from ndm.io.points import save_points
from ndm.prepare.qc import QCRenderer

RADII = {"lv_endo": 20.0, "lv_epi": 28.0, "rv": 24.0}


def write_case(folder, scale: float, rv_shift: float):
    """Spheres as the three surfaces (the RV's moved ``rv_shift`` mm along x), 50 points on each in their
    equatorial plane, one SAX plane: a case QCRenderer can draw."""
    folder.mkdir(parents=True)
    rows = []
    for surface in SURFACES:
        radius = RADII[surface] * scale
        centre = (rv_shift if surface == "rv" else 0.0, 0.0, 0.0)
        save_mesh(folder / f"{surface}.vtp", pv.Sphere(radius=radius, center=centre))
        angle = np.linspace(0.0, 2 * np.pi, 50, endpoint=False)
        rows += [{"x": centre[0] + radius * np.cos(a), "y": centre[1] + radius * np.sin(a), "z": centre[2],
                  "surface": surface, "view": "sax", "plane": 0} for a in angle]
    save_points(folder / "points.csv", pd.DataFrame(rows))
    (folder / "planes.json").write_text(json.dumps({"planes": [{"origin": [0, 0, 0], "normal": [0, 0, 1],
                                                               "view": "sax"}]}))
    return folder


def render(renderer: QCRenderer, case, png, title: str) -> np.ndarray:
    renderer.render(case, case / "points.csv", case / "planes.json", png, title=title)
    return plt.imread(png)


def test_reused_window_leaves_nothing_of_the_previous_picture(tmp_path):
    small = write_case(tmp_path / "small", 1.0, 0.0)
    large = write_case(tmp_path / "large", 1.6, 30.0)
    with QCRenderer((320, 240)) as renderer:
        render(renderer, large, tmp_path / "first.png", "large")
        reused = render(renderer, small, tmp_path / "reused.png", "small")
    with QCRenderer((320, 240)) as renderer:
        fresh = render(renderer, small, tmp_path / "fresh.png", "small")
        other = render(renderer, large, tmp_path / "other.png", "large")
    assert reused.shape == fresh.shape == (240, 320, 3)
    assert np.abs(reused - fresh).max() == pytest.approx(0.0, abs=2 / 255)
    assert np.abs(other - fresh).mean() > 0.01   # a different case draws a different picture
