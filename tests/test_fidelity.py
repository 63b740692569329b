"""Data fidelity on concentric spheres, where every distance is known: points on r = 30 mm, meshes at 32 / 33 mm."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import pyvista as pv

from ndm.anatomy import SURFACES
from ndm.evaluate.fidelity import FIDELITY_COLUMNS, write_fidelity
from ndm.io.mesh import save_mesh
from ndm.io.points import save_points


def _sphere(radius: float) -> pv.PolyData:
    return pv.Sphere(radius=radius, theta_resolution=240, phi_resolution=240).triangulate()


def _cloud(n_per_surface: int, radius: float, seed: int = 0) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    frames = []
    for surface in SURFACES:
        xyz = rng.normal(size=(n_per_surface, 3))
        xyz = radius * xyz / np.linalg.norm(xyz, axis=1, keepdims=True)
        frames.append(pd.DataFrame({"x": xyz[:, 0], "y": xyz[:, 1], "z": xyz[:, 2], "surface": surface,
                                    "view": "sax", "plane": "slice01"}))
    return pd.concat(frames, ignore_index=True)


def test_fidelity_and_peer_agreement_on_concentric_spheres(tmp_path):
    save_points(tmp_path / "points.csv", _cloud(200, 30.0))
    for surface in SURFACES:
        save_mesh(tmp_path / "ours" / f"{surface}.vtp", _sphere(32.0))
        save_mesh(tmp_path / f"peer_{surface}.vtp", _sphere(33.0))
    case = {"subject": "s1", "phase": "ED", "points": str(tmp_path / "points.csv"),
            "recon_dirs": {"ndm": str(tmp_path / "ours")},
            "peer": {s: str(tmp_path / f"peer_{s}.vtp") for s in SURFACES}}
    table = write_fidelity([case], ["ndm"], tmp_path / "f.csv", tmp_path / "fs.csv", tmp_path / "pa.csv",
                           tmp_path / "f.md", n_points=2000)
    assert tuple(pd.read_csv(tmp_path / "f.csv").columns) == FIDELITY_COLUMNS
    by = table.set_index(["method", "surface"])
    for surface in (*SURFACES, "pooled"):
        assert by.loc[("ndm", surface), "mean_mm"] == pytest.approx(2.0, abs=0.02)
        assert by.loc[("ndm", surface), "p95_mm"] == pytest.approx(2.0, abs=0.03)
        assert by.loc[("peer", surface), "mean_mm"] == pytest.approx(3.0, abs=0.02)
    assert by.loc[("ndm", "pooled"), "n_points"] == 600 and by.loc[("ndm", "lv_endo"), "n_points"] == 200
    agreement = pd.read_csv(tmp_path / "pa.csv")
    np.testing.assert_allclose(agreement["cd_mm"], 1.0, atol=0.1)
    assert "| ndm | ED | 2.00 / 2.0" in (tmp_path / "f.md").read_text()
