"""Differentiable point-to-triangle distance: known closest points, VTK's exact distances, gradients."""

from __future__ import annotations

import numpy as np
import pyvista as pv
import torch

from ndm.geometry.differentiable import closest_points_on_triangles, nearest_faces, point_to_mesh
from ndm.geometry.distance import point_to_mesh_mm

A, B, C = torch.tensor([0.0, 0.0, 0.0]), torch.tensor([4.0, 0.0, 0.0]), torch.tensor([0.0, 4.0, 0.0])


def test_closest_point_in_every_voronoi_region_of_a_triangle():
    queries = torch.tensor([[1.0, 1.0, 3.0],     # above the face: its projection
                            [-2.0, -1.0, 1.0],   # beyond vertex a
                            [6.0, -1.0, 0.0],    # beyond vertex b
                            [-1.0, 7.0, 2.0],    # beyond vertex c
                            [2.0, -3.0, 0.0],    # beyond edge ab
                            [-3.0, 2.0, 1.0],    # beyond edge ac
                            [3.0, 3.0, -1.0]])   # beyond edge bc: foot (2, 2, 0)
    expected = torch.tensor([[1.0, 1.0, 0.0], [0.0, 0.0, 0.0], [4.0, 0.0, 0.0], [0.0, 4.0, 0.0],
                             [2.0, 0.0, 0.0], [0.0, 2.0, 0.0], [2.0, 2.0, 0.0]])
    got = closest_points_on_triangles(queries, A.expand(7, 3), B.expand(7, 3), C.expand(7, 3))
    torch.testing.assert_close(got, expected)


def test_distances_equal_vtk_on_a_sphere_mesh():
    sphere = pv.Sphere(radius=20.0, theta_resolution=40, phi_resolution=20)
    vertices, faces = np.asarray(sphere.points, float), sphere.faces.reshape(-1, 4)[:, 1:]
    rng = np.random.default_rng(0)
    directions = rng.normal(size=(3000, 3))
    points = directions / np.linalg.norm(directions, axis=1, keepdims=True) * rng.uniform(12, 28, (3000, 1))
    expected = point_to_mesh_mm(points, vertices, faces)
    v, f, p = torch.tensor(vertices), torch.tensor(faces), torch.tensor(points)
    exact = point_to_mesh(p, v, f, nearest_faces(p, v, f, k=16)).numpy()
    assert np.abs(exact - expected).max() < 1e-9
    default = point_to_mesh(p, v, f).numpy()  # 8 candidates: the closest triangle is missed only near the poles
    assert np.quantile(np.abs(default - expected), 0.999) < 1e-9 and np.abs(default - expected).max() < 0.01


def test_the_gradient_of_a_distance_to_a_face_is_its_normal_and_moves_the_face():
    points = torch.tensor([[1.0, 1.0, 3.0]], requires_grad=True)
    vertices = torch.stack([A, B, C]).requires_grad_(True)
    distance = point_to_mesh(points, vertices, torch.tensor([[0, 1, 2]]))
    distance.sum().backward()
    torch.testing.assert_close(distance, torch.tensor([3.0]))
    torch.testing.assert_close(points.grad, torch.tensor([[0.0, 0.0, 1.0]]))
    # the face is pulled up along its normal, each vertex by its barycentric weight of the foot (1,1,0): 1/2, 1/4, 1/4
    torch.testing.assert_close(vertices.grad, -torch.tensor([[0.0, 0.0, 0.5], [0.0, 0.0, 0.25], [0.0, 0.0, 0.25]]))


def test_a_point_on_the_mesh_has_distance_zero_and_a_finite_gradient():
    vertices = torch.stack([A, B, C]).requires_grad_(True)
    points = vertices.detach()[:2].clone().requires_grad_(True)
    distance = point_to_mesh(points, vertices, torch.tensor([[0, 1, 2]]))
    distance.sum().backward()
    assert float(distance.detach().abs().max()) == 0.0
    assert torch.isfinite(points.grad).all() and torch.isfinite(vertices.grad).all()


def test_the_winning_candidate_alone_gives_the_minimum_and_its_gradient():
    """The distance recomputed for the closest of 8 candidates only equals the minimum over all 8 of the full
    closest-point computation (min over the candidates' distances), in value and in gradient to points and vertices."""
    sphere = pv.Sphere(radius=2.0, theta_resolution=12, phi_resolution=8)
    faces = torch.tensor(sphere.faces.reshape(-1, 4)[:, 1:])
    torch.manual_seed(0)
    vertices = torch.tensor(np.asarray(sphere.points)) + 0.05 * torch.randn(len(sphere.points), 3)
    vertices.requires_grad_(True)
    points = (2.5 * torch.randn(200, 3, dtype=vertices.dtype)).requires_grad_(True)
    candidates = nearest_faces(points, vertices, faces)
    tri = faces[candidates]
    closest = closest_points_on_triangles(points[:, None], *vertices[tri].unbind(2))
    full = (closest - points[:, None]).norm(dim=-1).amin(1)
    expected = torch.autograd.grad(full.sum(), (points, vertices))
    got = point_to_mesh(points, vertices, faces, candidates)
    torch.testing.assert_close(got, full)
    for g, e in zip(torch.autograd.grad(got.sum(), (points, vertices)), expected):
        torch.testing.assert_close(g, e)
