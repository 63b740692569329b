"""Nearest-neighbour queries: facing sheets of a mesh and normals of a point sample, on shapes whose answer is known."""

from __future__ import annotations

import numpy as np
import pytest
import pyvista as pv

from ndm.geometry.spatial import facing_pairs, point_normals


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


def test_point_normals_of_a_dense_sphere_sample_are_radial():
    """2,000 points uniform on a sphere of radius 30: each estimated normal is within 6 degrees of the radius
    (|cos| > 0.994; mean 0.9996), whatever the sign."""
    rng = np.random.default_rng(0)
    directions = rng.normal(size=(2000, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    cosines = np.abs(np.einsum("ij,ij->i", point_normals(30.0 * directions, k=12), directions))
    assert cosines.min() > 0.99 and cosines.mean() > 0.999


def test_point_normals_of_a_plane_are_its_normal_and_k_is_checked():
    """Points of the plane z = x (normal (1, 0, -1) / sqrt 2) give that normal exactly; k beyond N is an error."""
    rng = np.random.default_rng(1)
    xy = rng.uniform(-1, 1, size=(200, 2))
    normals = point_normals(np.column_stack([xy, xy[:, 0]]), k=8)
    np.testing.assert_allclose(np.abs(normals @ np.array([1.0, 0.0, -1.0]) / np.sqrt(2)), 1.0, atol=1e-9)
    with pytest.raises(ValueError, match="k"):
        point_normals(np.zeros((5, 3)), k=8)
