"""Nearest-neighbour queries: facing sheets of a mesh, on shapes whose answer is known."""

from __future__ import annotations

import numpy as np
import pyvista as pv

from ndm.geometry.spatial import facing_pairs


def _sphere(z_scale: float) -> tuple[np.ndarray, np.ndarray]:
    sphere = pv.Sphere(radius=1.0, theta_resolution=48, phi_resolution=48).triangulate()
    vertices = np.asarray(sphere.points, dtype=float) * [1.0, 1.0, z_scale]
    return vertices, sphere.faces.reshape(-1, 4)[:, 1:]


def test_a_round_sphere_has_no_facing_sheets():
    """Within 0.2 (three grid cells) every neighbour of a unit sphere's vertex lies on the same smooth sheet."""
    vertices, faces = _sphere(1.0)
    assert len(facing_pairs(vertices, faces, 0.2)) == 0


def test_a_flattened_sphere_pairs_its_top_with_its_bottom():
    """A sphere squashed to 0.02 thick is two sheets 0.02 apart at its centre: the pairs join a top vertex to a
    bottom one (z of opposite signs) and reach the centre, where the sheets are closest."""
    vertices, faces = _sphere(0.01)
    pairs = facing_pairs(vertices, faces, 0.05)
    assert len(pairs) > 100
    assert np.all(pairs[:, 0] < pairs[:, 1])
    assert np.all(vertices[pairs[:, 0], 2] * vertices[pairs[:, 1], 2] < 0)
    assert np.linalg.norm(vertices[pairs].mean(1)[:, :2], axis=1).min() < 0.1
    assert np.all(np.linalg.norm(vertices[pairs[:, 0]] - vertices[pairs[:, 1]], axis=1) <= 0.05)
