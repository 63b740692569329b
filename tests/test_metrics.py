"""Known-answer tests for ``ndm.geometry`` and ``ndm.evaluate.metrics`` (all distances in mm)."""

from __future__ import annotations

import numpy as np
import pytest
import pyvista as pv
import vtk
from scipy.optimize import linear_sum_assignment
from scipy.spatial.distance import cdist

from ndm.evaluate.metrics import (chamfer_floor_mm, chamfer_paper_mm2, distance_metrics, emd_mm, enf,
                                  mesh_metrics, normal_consistency, p2f_mm)
from ndm.geometry import chamfer_mm, edge_face_pairs, hd95_mm, point_to_mesh_mm, sample_surface, self_intersection
from ndm.geometry.intersection import _enclosing_spheres, _triangles_intersect
from ndm.io.mesh import to_polydata, triangles

def _grid(corner: np.ndarray, du: np.ndarray, dv: np.ndarray, nu: int, nv: int) -> tuple[np.ndarray, np.ndarray]:
    """Flat ``nu x nv`` grid of unit cells spanned by ``du, dv`` from ``corner``, each cell split along
    the diagonal from its ``(i, j)`` to its ``(i + 1, j + 1)`` corner -> vertices, faces."""
    i, j = np.meshgrid(np.arange(nu + 1), np.arange(nv + 1), indexing="ij")
    vertices = corner + i.reshape(-1, 1) * du + j.reshape(-1, 1) * dv
    a, b = np.meshgrid(np.arange(nu), np.arange(nv), indexing="ij")
    corner_index = (a * (nv + 1) + b).ravel()  # vertex (a, b); (a + 1, b) is + nv + 1, (a, b + 1) is + 1
    c00, c10, c11, c01 = corner_index, corner_index + nv + 1, corner_index + nv + 2, corner_index + 1
    lower = np.stack([c00, c10, c11], axis=1)
    upper = np.stack([c00, c11, c01], axis=1)
    return vertices.astype(float), np.vstack([lower, upper])


# ---------------------------------------------------------------------------------------- whole meshes
def test_concentric_spheres_are_2mm_apart():
    gt = pv.Icosphere(radius=30.0, nsub=5)  # 20,480 faces, edge ~1 mm: faces sit < 0.005 mm inside
    pred = pv.Icosphere(radius=32.0, nsub=5)
    m = mesh_metrics(pred, gt, n_points=3000, seed=0)
    assert set(m) == {"cd_mm", "emd_mm", "p2f_mm", "nc", "enf", "si", "hd95_mm", "cd_floor_mm", "s2s_mean_mm",
                      "s2s_p95_mm", "cd_paper_mm2"}
    # exact surface distances: every point of one sphere is 2 mm from the other
    for key in ("p2f_mm", "s2s_mean_mm", "s2s_p95_mm"):
        assert m[key] == pytest.approx(2.0, rel=0.01), key
    # between independent samplings a nearest sample also lies sideways: 2 mm <= d <= sqrt(2^2 + r^2), r the
    # lateral nearest-sample distance, about the floor (Poisson: E r = 0.5 sqrt(area / n))
    assert 2.0 <= m["cd_mm"] <= np.hypot(2.0, 1.5 * m["cd_floor_mm"])
    assert 2.0 <= m["emd_mm"] <= 2.0 + m["cd_floor_mm"]
    assert m["nc"] > 0.999
    assert m["enf"] == 0.0
    assert m["si"] == 0.0


def test_identical_meshes_score_the_floor_and_no_surface_distance():
    mesh = pv.Icosphere(radius=30.0, nsub=4)
    m = mesh_metrics(mesh, mesh, n_points=1000, seed=3)
    assert m["cd_mm"] == m["cd_floor_mm"] > 0.5  # two independent samplings of one surface
    for key in ("p2f_mm", "s2s_mean_mm", "s2s_p95_mm"):
        assert m[key] < 1e-9, key
    assert m["nc"] > 0.99
    assert m["enf"] == 0.0 and m["si"] == 0.0


def test_chamfer_floor_of_a_sphere_matches_the_poisson_expectation():
    """Two independent uniform samplings of n points on a surface of area A: the nearest of n points lies at
    E d = 0.5 sqrt(A / n) (planar Poisson process of density n / A; curvature is negligible at 30 mm)."""
    sphere = pv.Icosphere(radius=30.0, nsub=6)
    area = sphere.area
    for n in (1000, 3000):
        expected = 0.5 * np.sqrt(area / n)
        floors = [chamfer_floor_mm(*triangles(sphere), n, seed) for seed in (0, 10)]
        # SD of a mean of n nearest distances (Rayleigh: sd = 0.52 E d) is 0.52 E d / sqrt(n) < 1.7 %
        assert np.mean(floors) == pytest.approx(expected, rel=0.04), n


def test_paper_convention_sums_the_squared_directions():
    a = np.stack(np.meshgrid(np.arange(10.0), np.arange(10.0), [0.0]), axis=-1).reshape(-1, 3) * 2.0
    b = a + np.array([0.3, 0.4, 0.0])  # every nearest neighbour, both ways, is 0.5 mm away
    assert chamfer_paper_mm2(a, b) == pytest.approx(2 * 0.25)
    assert chamfer_mm(a, b) == pytest.approx(0.5)


def test_exact_emd_equals_the_optimal_assignment():
    rng = np.random.default_rng(4)
    a, b = rng.normal(size=(400, 3)) * 10, rng.normal(size=(400, 3)) * 10 + 1.0
    rows, cols = linear_sum_assignment(cdist(a, b))
    assert emd_mm(a, b) == pytest.approx(np.linalg.norm(a[rows] - b[cols], axis=1).mean(), rel=1e-12)


# ---------------------------------------------------------------------------------------- sampling
def test_sampling_is_uniform_by_area_on_the_mesh_and_seeded():
    vertices = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [2, 0, 0], [5, 0, 0], [2, 1, 0]], dtype=float)
    faces = np.array([[0, 1, 2], [3, 4, 5]])  # areas 0.5 and 1.5
    n = 20_000
    pts, nrm = sample_surface(vertices, faces, n, seed=7)
    assert pts.shape == (n, 3) and nrm.shape == (n, 3)
    small = pts[:, 0] < 1.5
    assert small.mean() == pytest.approx(0.25, abs=0.015)  # 5 sigma
    # uniform inside each triangle: the sample mean is the centroid
    np.testing.assert_allclose(pts[small].mean(axis=0), [1 / 3, 1 / 3, 0], atol=0.02)
    np.testing.assert_allclose(pts[~small].mean(axis=0), [3.0, 1 / 3, 0], atol=0.03)
    assert p2f_mm(pts, vertices, faces) < 1e-12
    np.testing.assert_array_equal(nrm, np.tile([0.0, 0.0, 1.0], (n, 1)))
    again, _ = sample_surface(vertices, faces, n, seed=7)
    other, _ = sample_surface(vertices, faces, n, seed=8)
    np.testing.assert_array_equal(pts, again)
    assert not np.array_equal(pts, other)


# ---------------------------------------------------------------------------------------- point sets
def test_chamfer_and_hd95_by_hand():
    a = np.array([[0.0, 0, 0]])
    b = np.array([[1.0, 0, 0], [3.0, 0, 0]])
    assert chamfer_mm(a, b) == pytest.approx((1.0 + (1.0 + 3.0) / 2) / 2)
    assert hd95_mm(a, b) == pytest.approx(1.0 + 0.9 * 2.0)  # pooled [1, 1, 3], rank 0.95 * 2 = 1.9


def test_emd_of_a_shifted_permutation_is_the_shift():
    """mean |a_i - b_s(i)| >= |mean(a_i - b_s(i))| = |t| for every s, and the true matching attains it."""
    rng = np.random.default_rng(0)
    a = rng.uniform(-10, 10, (300, 3))
    t = np.array([0.3, -0.2, 0.15])
    b = a[rng.permutation(300)] + t
    assert emd_mm(a, b) == pytest.approx(np.linalg.norm(t), abs=1e-12)
    assert emd_mm(a, b, approximate=True) >= np.linalg.norm(t) - 1e-12


def test_emd_approximate_is_an_upper_bound_close_to_exact():
    mesh = pv.Icosphere(radius=30.0, nsub=4)
    v, f = triangles(mesh)
    a, _ = sample_surface(v, f, 2000, seed=0)
    b, _ = sample_surface(v, f, 2000, seed=1)
    exact, approx = emd_mm(a, b), emd_mm(a, b, approximate=True)
    assert exact - 1e-12 <= approx <= 1.02 * exact


def test_emd_requires_equal_sizes():
    with pytest.raises(ValueError):
        emd_mm(np.zeros((3, 3)), np.zeros((4, 3)))


def test_normal_consistency_by_hand():
    pts = np.array([[0.0, 0, 0], [10.0, 0, 0]])
    z = np.tile([0.0, 0, 1], (2, 1))
    assert normal_consistency(pts, z, pts, -z) == 1.0  # orientation ignored
    assert normal_consistency(pts, z, pts, np.tile([1.0, 0, 0], (2, 1))) == 0.0
    tilted = np.tile([0.0, 0.6, 0.8], (2, 1))
    assert normal_consistency(pts, z, pts + [0, 0, 1], tilted) == pytest.approx(0.8)


# ---------------------------------------------------------------------------------------- point to mesh
@pytest.mark.parametrize(
    ("point", "expected"),
    [
        ((1.0, 1.0, 5.0), 5.0),  # above the interior: the height
        ((1.0, 1.0, -2.5), 2.5),  # below the interior
        ((2.0, -3.0, 4.0), 5.0),  # beyond edge ab (y = 0)
        ((3.0, 3.0, 2.0), np.sqrt(2.0 + 4.0)),  # beyond edge bc (x + y = 4)
        ((-1.0, 2.0, 0.0), 1.0),  # beyond edge ca (x = 0), in plane
        ((-3.0, -4.0, 0.0), 5.0),  # beyond vertex a
        ((5.0, -1.0, 0.0), np.sqrt(2.0)),  # beyond vertex b
        ((-1.0, 6.0, 2.0), 3.0),  # beyond vertex c
    ],
)
def test_point_to_triangle_by_hand(point, expected):
    vertices = np.array([[0.0, 0, 0], [4.0, 0, 0], [0.0, 4, 0]])
    d = point_to_mesh_mm(np.array([point]), vertices, np.array([[0, 1, 2]]))
    assert d[0] == pytest.approx(expected, abs=1e-12)


def test_point_to_mesh_matches_vtk_exact_distance():
    mesh = pv.Icosphere(radius=30.0, nsub=4)
    v, f = triangles(mesh)
    points = np.random.default_rng(2).normal(scale=25.0, size=(500, 3))
    implicit = vtk.vtkImplicitPolyDataDistance()
    implicit.SetInput(mesh)
    expected = np.abs([implicit.EvaluateFunction(p) for p in points])
    np.testing.assert_allclose(point_to_mesh_mm(points, v, f), expected, atol=1e-9)


# ---------------------------------------------------------------------------------------- ENF
def test_enf_one_flipped_face_flags_it_and_its_three_neighbours():
    v, f = triangles(pv.Icosphere(radius=30.0, nsub=2))  # 320 faces, closed, consistently outward
    assert enf(v, f) == 0.0
    f = f.copy()
    f[17] = f[17, ::-1]
    assert enf(v, f) == 4 / len(f)


# ---------------------------------------------------------------------------------------- SI
def test_self_intersection_of_two_crossing_grids():
    """Grid A: z = 0, x, y in [0, 4] (16 cells, 32 faces). Grid B: y = 1.5, x in [-0.7, 4.3],
    z in [-1.3, 2.7] (20 cells, 40 faces). They cross along y = 1.5, z = 0, x in [0, 4].

    A: the line y = 1.5 runs through the 4 cells of row y in [1, 2]; it meets each cell's diagonal at
    x = i + 0.5, so both triangles of each cell cross: 8 faces. B: the line z = 0 runs through row
    z in [-0.3, 0.7]; the diagonal of the cell starting at x0 meets it at x0 + 0.3. Cell x0 = -0.7 holds
    the segment x in [0, 0.3], right of its diagonal point -0.4: 1 face; cells 0.3, 1.3, 2.3 are crossed
    fully: 6 faces; cell 3.3 holds x in [3.3, 4], through its diagonal point 3.6: 2 faces. Total 17/72.
    No vertex of either grid lies on the other's plane, so no crossing is a mere touch."""
    va, fa = _grid(np.array([0.0, 0, 0]), np.array([1.0, 0, 0]), np.array([0.0, 1, 0]), 4, 4)
    vb, fb = _grid(np.array([-0.7, 1.5, -1.3]), np.array([1.0, 0, 0]), np.array([0.0, 0, 1]), 5, 4)
    vertices = np.vstack([va, vb])
    faces = np.vstack([fa, fb + len(va)])
    assert self_intersection(vertices, faces) == 17 / 72
    assert self_intersection(va, fa) == 0.0 and self_intersection(vb, fb) == 0.0


def test_self_intersection_skips_pairs_sharing_a_vertex():
    vertices = np.array([[0.0, 0, 0], [2, -1, 0], [2, 1, 0], [1, 0, -1], [1, 0, 1]])
    faces = np.array([[0, 1, 2], [0, 3, 4]])  # cross along x in [0, 1] but share vertex 0
    assert self_intersection(vertices, faces) == 0.0
    assert _triangles_intersect(vertices[faces[:1]], vertices[faces[1:]])[0]


def test_self_intersection_coplanar_pairs():
    t1 = [[0.0, 0, 0], [2, 0, 0], [0, 2, 0]]
    overlapping = [[0.5, 0.5, 0], [3, 0.5, 0], [0.5, 3, 0]]
    disjoint = [[2.0, 2, 0], [4, 2, 0], [2, 4, 0]]
    faces = np.array([[0, 1, 2], [3, 4, 5]])
    assert self_intersection(np.array(t1 + overlapping), faces) == 1.0
    assert self_intersection(np.array(t1 + disjoint), faces) == 0.0


def test_self_intersection_broad_phase_misses_no_pair():
    """Two overlapping closed spheres in one mesh: the broad phase must find every crossing pair that an
    all-pairs sweep with the same exact predicate finds."""
    s1, s2 = pv.Icosphere(radius=10.0, nsub=2), pv.Icosphere(radius=8.0, nsub=2, center=(7.0, 2.0, 1.0))
    v1, f1 = triangles(s1)
    v2, f2 = triangles(s2)
    vertices, faces = np.vstack([v1, v2]), np.vstack([f1, f2 + len(v1)])
    i, j = np.triu_indices(len(faces), k=1)
    apart = ~np.any(faces[i][:, :, None] == faces[j][:, None, :], axis=(1, 2))
    i, j = i[apart], j[apart]
    hit = _triangles_intersect(vertices[faces[i]], vertices[faces[j]])
    expected = len(np.unique(np.concatenate([i[hit], j[hit]]))) / len(faces)
    si = self_intersection(vertices, faces)
    assert si > 0.0
    assert si == expected
    assert mesh_metrics(to_polydata(vertices, faces), s1, n_points=200)["si"] == si


def test_enclosing_spheres_of_an_acute_and_an_obtuse_triangle():
    """Equilateral, side 2: the circumscribed sphere, centre the centroid, radius 2 / sqrt(3). Obtuse (a sliver with
    corners (0, 0), (4, 0), (2, 0.5)): the sphere on the longest edge, centre (2, 0), radius 2, where the sphere about
    the centroid would need radius |(4, 0) - (2, 1/6)| = 2.007."""
    tri = np.array([[[0.0, 0, 0], [2.0, 0, 0], [1.0, np.sqrt(3.0), 0]],
                    [[0.0, 0, 1], [4.0, 0, 1], [2.0, 0.5, 1]]])
    centre, radius = _enclosing_spheres(tri)
    np.testing.assert_allclose(centre, [[1.0, 1 / np.sqrt(3.0), 0], [2.0, 0, 1]], atol=1e-12)
    np.testing.assert_allclose(radius, [2 / np.sqrt(3.0), 2.0], atol=1e-12)


def test_self_intersection_broad_phase_misses_no_pair_among_slivers():
    """A fan of 60 slivers around a pole and 3 rings after it (like a surface's apex cap: rings 0.2 apart and about 0.01
    high), its vertices jittered by up to 0.06 so that it folds: the broad phase finds every crossing pair an all-pairs
    sweep finds."""
    n_v, rings = 60, 4
    angle = 2 * np.pi * np.arange(n_v) / n_v
    vertices = [[0.0, 0.0, 0.0]]
    for k in range(1, rings + 1):
        vertices += [[0.2 * k * np.cos(a), 0.2 * k * np.sin(a), 0.01 * k * k] for a in angle]
    faces = [[0, 1 + j, 1 + (j + 1) % n_v] for j in range(n_v)]
    for k in range(rings - 1):
        for j in range(n_v):
            a, b = 1 + k * n_v + j, 1 + k * n_v + (j + 1) % n_v
            faces += [[a, a + n_v, b], [b, a + n_v, b + n_v]]
    vertices = np.asarray(vertices) + np.random.default_rng(0).uniform(-0.06, 0.06, (len(vertices), 3))
    faces = np.asarray(faces)
    i, j = np.triu_indices(len(faces), k=1)
    apart = ~np.any(faces[i][:, :, None] == faces[j][:, None, :], axis=(1, 2))
    i, j = i[apart], j[apart]
    hit = _triangles_intersect(vertices[faces[i]], vertices[faces[j]])
    expected = len(np.unique(np.concatenate([i[hit], j[hit]]))) / len(faces)
    assert expected > 0.0
    assert self_intersection(vertices, faces) == expected


def test_self_intersection_one_large_face_through_a_fine_grid():
    """A large triangle in y = 1.5 spans x in [-0.5, 4.5] at z = 0, so it crosses both faces of each of
    the 4 cells of row y in [1, 2] of grid A (as above): 8 + 1 of 33 faces."""
    va, fa = _grid(np.array([0.0, 0, 0]), np.array([1.0, 0, 0]), np.array([0.0, 1, 0]), 4, 4)
    big = np.array([[-1.0, 1.5, -1.0], [5.0, 1.5, -1.0], [2.0, 1.5, 5.0]])
    vertices = np.vstack([va, big])
    faces = np.vstack([fa, [[len(va), len(va) + 1, len(va) + 2]]])
    assert self_intersection(vertices, faces) == 9 / 33


def test_point_to_mesh_ignores_zero_area_faces():
    vertices = np.array([[0.0, 0, 0], [4.0, 0, 0], [0.0, 4, 0], [2.0, 0, 0]])
    faces = np.array([[0, 1, 2], [0, 3, 1]])  # the second face is a segment along edge ab
    d = point_to_mesh_mm(np.array([[1.0, 1, 3], [2.0, -1, 0]]), vertices, faces)
    np.testing.assert_allclose(d, [3.0, 1.0], atol=1e-12)


def test_distance_metrics_are_those_of_mesh_metrics():
    pred, gt = pv.Icosphere(radius=31.0, nsub=3), pv.Icosphere(radius=30.0, nsub=4)
    full = mesh_metrics(pred, gt, n_points=500, seed=2)
    light = distance_metrics(pred, gt, n_points=500, seed=2)
    assert light == {k: full[k] for k in ("cd_mm", "p2f_mm", "hd95_mm")}


def test_edge_face_pairs_of_a_strip_a_lone_face_and_a_non_manifold_edge():
    """Two triangles on edge (1, 2): one pair; a lone triangle: none; three triangles on edge (0, 1): all 3 pairs."""
    np.testing.assert_array_equal(np.sort(edge_face_pairs(np.array([[0, 1, 2], [2, 1, 3]])), axis=1), [[0, 1]])
    assert edge_face_pairs(np.array([[0, 1, 2]])).shape == (0, 2)
    fan = edge_face_pairs(np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4]]))
    assert sorted(map(tuple, np.sort(fan, axis=1))) == [(0, 1), (0, 2), (1, 2)]
