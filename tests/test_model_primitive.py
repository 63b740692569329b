"""Known-answer and mesh-quality tests of the deformable primitive and its (u, v) topology."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from scipy.spatial import cKDTree

from ndm.anatomy import SURFACES
from ndm.io.mesh import to_polydata
from ndm.model import NDM, NDMConfig, PrimitiveParams, faces, grid_uv, superquadric_points
from ndm.model.primitive import interpolate_knots, quaternion_multiply, quaternion_to_matrix
from ndm.model.topology import grid_edges, n_vertices

RESOLUTIONS = [(50, 100), (17, 33)]


def constant_params(surface: str, a0=1.0, a1=0.5, a2=0.5, a3=1.0, a1_septal=None, n_knots=50,
                    centre=(0.0, 0.0, 0.0), quaternion=(1.0, 0.0, 0.0, 0.0)) -> PrimitiveParams:
    u_knots, _ = grid_uv(surface, n_knots, 3)
    full = lambda value: torch.full((1, n_knots), float(value), dtype=torch.float64)  # noqa: E731
    return PrimitiveParams(
        a0=torch.tensor([a0], dtype=torch.float64), a1=full(a1), a2=full(a2), a3=full(a3),
        exo=full(0.0), eyo=full(0.0), centre=torch.tensor([centre], dtype=torch.float64),
        quaternion=torch.tensor([quaternion], dtype=torch.float64), u_knots=u_knots,
        a1_septal=None if a1_septal is None else full(a1_septal),
    )


@pytest.mark.parametrize("surface", SURFACES)
@pytest.mark.parametrize("n_u, n_v", RESOLUTIONS)
def test_constant_parameters_give_the_analytic_ellipsoid(surface, n_u, n_v):
    u, v = grid_uv(surface, n_u, n_v)
    pts = superquadric_points(constant_params(surface), u, v)[0]
    assert pts.shape == (n_vertices(surface, n_u, n_v), 3)
    assert torch.allclose((pts[:, 0] / 0.5) ** 2 + (pts[:, 1] / 0.5) ** 2 + pts[:, 2] ** 2,
                          torch.ones(len(pts), dtype=pts.dtype), atol=1e-6)
    assert pts[:, 2].min() == pytest.approx(-1.0, abs=1e-7)
    assert pts[:, 2].max() == pytest.approx(math.sin(math.pi / 6), abs=1e-6)  # every surface: open base at 30 deg
    assert pts[0].tolist() == pytest.approx([0.0, 0.0, -1.0], abs=1e-7)  # vertex 0 is the apex


def test_rv_halves_have_their_own_x_scale_and_meet_continuously():
    params = constant_params("rv", a0=0.8, a1=0.7, a2=0.9, a3=1.0, a1_septal=-0.2)
    u, v = torch.linspace(-1.5, 1.5, 31, dtype=torch.float64), grid_uv("rv", 3, 100)[1]  # no pole rows
    x, y, z = superquadric_points(params, u, v)[0].reshape(31, 100, 3).unbind(-1)
    septal = torch.cos(v) < 0
    a1 = torch.where(septal, 0.2, 0.7)
    assert torch.allclose((x / (0.8 * a1)) ** 2 + (y / 0.72) ** 2 + (z / 0.8) ** 2,
                          torch.ones_like(x), atol=1e-6)
    # The negative septal scale makes a crescent: the septal half at v faces the free-wall node at pi - v
    # (same y, z) at x scaled by 0.2 / 0.7, so it bulges toward the free wall and stays inside it.
    mirror = (50 - torch.arange(100)) % 100
    assert torch.allclose(y[:, septal], y[:, mirror][:, septal], atol=1e-6)
    assert torch.allclose(x[:, septal], 0.2 / 0.7 * x[:, mirror][:, septal], atol=1e-6)
    assert (x >= -1e-6).all()
    # Seam continuity: approaching cos v = 0 from either half, the x coordinate goes to 0.
    eps = torch.tensor([math.pi / 2 - 1e-6, math.pi / 2 + 1e-6], dtype=torch.float64)
    seam = superquadric_points(params, torch.tensor([0.0]), eps)
    assert (seam[0, 0] - seam[0, 1]).abs().max() < 1e-5


def test_the_septal_power_shapes_the_septum_and_its_horns():
    """With septal power 2 the septum's x at v is its free-wall mirror's times (0.2 / 0.7) |cos v|, the surface is
    still continuous at the seam, and the septum leaves the horn at the finite slope x / (y_tip - y) ->
    2 |a1_septal| / a2 = 0.444 (a0 cos u cancels), while the free wall's grows without bound (its tangent is
    vertical); with power 1 both are vertical there (a cusp)."""
    params = constant_params("rv", a0=0.8, a1=0.7, a2=0.9, a3=1.0, a1_septal=-0.2)
    squared = PrimitiveParams(**{**params.__dict__, "septal_power": torch.tensor([2.0], dtype=torch.float64)})
    u, v = torch.linspace(-1.5, 1.5, 31, dtype=torch.float64), grid_uv("rv", 3, 100)[1]
    x, y, _ = superquadric_points(squared, u, v)[0].reshape(31, 100, 3).unbind(-1)
    septal, mirror = torch.cos(v) < 0, (50 - torch.arange(100)) % 100
    assert torch.allclose(x[:, septal], 0.2 / 0.7 * torch.cos(v[septal]).abs() * x[:, mirror][:, septal], atol=1e-6)
    assert torch.allclose(y[:, septal], y[:, mirror][:, septal], atol=1e-6)
    delta = 1e-3
    for power, septum_slope in ((2.0, 2 * 0.2 / 0.9), (1.0, None)):
        p = PrimitiveParams(**{**params.__dict__, "septal_power": torch.tensor([power], dtype=torch.float64)})
        near = torch.tensor([math.pi / 2 - delta, math.pi / 2, math.pi / 2 + delta], dtype=torch.float64)
        (free, tip, septum), = superquadric_points(p, torch.tensor([0.0], dtype=torch.float64), near)
        slope = lambda q: float(q[0] / (tip[1] - q[1]))  # noqa: E731
        assert slope(free) > 1000
        if septum_slope is None:
            assert slope(septum) > 1000 * 0.2 / 0.7
        else:
            assert slope(septum) == pytest.approx(septum_slope, rel=1e-3)
    with pytest.raises(ValueError, match="rv_septal_power must be at least 1"):
        NDMConfig(rv_septal_power=0.5)


def test_pose_is_rotation_then_centre():
    angle = math.radians(30)
    q = (math.cos(angle / 2), math.sin(angle / 2), 0.0, 0.0)  # 30 degrees about x
    centre = (0.1, -0.2, 0.3)
    u, v = grid_uv("lv_endo", 17, 33)
    shape = {"a0": 0.7, "a1": 0.4, "a2": 0.6}
    local = superquadric_points(constant_params("lv_endo", **shape), u, v)[0]
    posed = superquadric_points(constant_params("lv_endo", **shape, centre=centre, quaternion=q), u, v)[0]
    c, s = math.cos(angle), math.sin(angle)
    rot = torch.tensor([[1, 0, 0], [0, c, -s], [0, s, c]], dtype=torch.float64)
    assert torch.allclose(posed, local @ rot.T + torch.tensor(centre, dtype=torch.float64), atol=1e-12)


def test_quaternions():
    q = torch.tensor([math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4)], dtype=torch.float64)
    rot = quaternion_to_matrix(q)
    assert torch.allclose(rot @ torch.tensor([1.0, 0, 0], dtype=torch.float64),
                          torch.tensor([0.0, 1, 0], dtype=torch.float64), atol=1e-12)  # RV local x -> +y
    qs = torch.nn.functional.normalize(torch.randn(5, 4, dtype=torch.float64), dim=-1)
    rs = quaternion_to_matrix(qs)
    assert torch.allclose(rs @ rs.transpose(1, 2), torch.eye(3, dtype=torch.float64).expand(5, 3, 3), atol=1e-12)
    assert torch.allclose(torch.linalg.det(rs), torch.ones(5, dtype=torch.float64))
    assert torch.allclose(quaternion_to_matrix(quaternion_multiply(qs, qs.flip(0))), rs @ rs.flip(0), atol=1e-12)


def test_parameter_functions_densify_by_linear_interpolation():
    knots, _ = grid_uv("lv_endo", 10, 3)
    values = (2.0 * knots + 1.0)[None].double()
    fine, _ = grid_uv("lv_endo", 37, 3)
    assert torch.allclose(interpolate_knots(values, knots, fine), (2.0 * fine + 1.0)[None].double(), atol=1e-6)
    assert torch.allclose(interpolate_knots(values, knots, knots), values, atol=1e-6)


# ----------------------------------------------------------------------------------------- mesh quality
def prior_meshes(n_u: int, n_v: int) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Per surface: posed prior vertices, faces and the prior centre (untrained model at "centre")."""
    torch.manual_seed(0)
    config = NDMConfig()
    model = NDM(config)
    with torch.no_grad():
        out = model.decode(torch.zeros(1, config.latent), "centre", resolution=(n_u, n_v))
    return {s: (out[s].vertices[0].double().numpy(), out[s].faces.numpy(), np.array(config.priors[s].centre))
            for s in SURFACES}


def unique_edges(tri: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    directed = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
    und, counts = np.unique(np.sort(directed, 1), axis=0, return_counts=True)
    return und, counts


def segment_hits_triangle(p0, p1, a, b, c, eps=1e-12) -> np.ndarray:
    """Vectorised Moller-Trumbore: does segment p0-p1 cross triangle abc (arrays (n, 3))? Touching counts
    as a hit (conservative). Coplanar segment/triangle pairs (det ~ 0) are not detected."""
    d = p1 - p0
    e1, e2 = b - a, c - a
    h = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, h)
    ok = np.abs(det) > eps
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    s = p0 - a
    uu = inv * np.einsum("ij,ij->i", s, h)
    qv = np.cross(s, e1)
    vv = inv * np.einsum("ij,ij->i", d, qv)
    t = inv * np.einsum("ij,ij->i", e2, qv)
    tol = 1e-9
    return ok & (uu >= -tol) & (vv >= -tol) & (uu + vv <= 1 + tol) & (t >= -tol) & (t <= 1 + tol)


def self_intersecting_pairs(vertices: np.ndarray, tri: np.ndarray) -> int:
    """Exact narrow phase (edge-triangle crossings, both ways) on every pair of faces that share no vertex
    and whose bounding spheres (about their centroids) overlap: a superset of the intersecting pairs."""
    corners = vertices[tri]  # (F, 3, 3)
    centroids = corners.mean(1)
    radius = np.linalg.norm(corners - centroids[:, None], axis=-1).max()
    pairs = cKDTree(centroids).query_pairs(2 * radius + 1e-12, output_type="ndarray")
    share = (tri[pairs[:, 0]][:, :, None] == tri[pairs[:, 1]][:, None, :]).any((1, 2))
    pairs = pairs[~share]
    hits = np.zeros(len(pairs), dtype=bool)
    for first, second in ((0, 1), (1, 0)):
        seg, other = corners[pairs[:, first]], corners[pairs[:, second]]
        for i, j in ((0, 1), (1, 2), (2, 0)):
            hits |= segment_hits_triangle(seg[:, i], seg[:, j], other[:, 0], other[:, 1], other[:, 2])
    return int(hits.sum())


@pytest.mark.parametrize("n_u, n_v", RESOLUTIONS)
def test_prior_meshes_are_manifold_outward_and_free_of_self_intersections(n_u, n_v):
    for surface, (vertices, tri, centre) in prior_meshes(n_u, n_v).items():
        assert len(vertices) == 1 + (n_u - 1) * n_v  # apex pole + rows; every surface is open at its base
        # no degenerate faces
        assert (tri[:, 0] != tri[:, 1]).all() and (tri[:, 1] != tri[:, 2]).all() and (tri[:, 0] != tri[:, 2]).all()
        normals = np.cross(vertices[tri[:, 1]] - vertices[tri[:, 0]], vertices[tri[:, 2]] - vertices[tri[:, 0]])
        assert (np.linalg.norm(normals, axis=1) > 1e-8).all()
        # manifold: every edge in 1 or 2 faces; boundary edges exactly the basal rim
        edges, counts = unique_edges(tri)
        assert set(counts.tolist()) <= {1, 2}
        rim = set(range(len(vertices) - n_v, len(vertices)))
        boundary = edges[counts == 1]
        assert len(boundary) == n_v and set(boundary.ravel()) == rim
        # consistently oriented: every directed edge occurs once
        directed = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
        assert len(np.unique(directed, axis=0)) == len(directed)
        # Euler characteristic of a disc
        assert len(vertices) - len(edges) + len(tri) == 1
        # outward: the LV priors are star-shaped about their centre; the RV is a crescent whose septal half
        # (local x = normalised y below the free wall's) is concave, its outward normals toward the axis
        centroids = vertices[tri].mean(1)
        outward = np.einsum("ij,ij->i", normals, centroids - centre)
        if surface == "rv":
            cos_v = np.cos(2 * np.pi * ((tri - 1) % n_v) / n_v)  # vertex order: apex pole, then rows (v fastest)
            rows = (tri > 0).all(1)
            septal, free_wall = rows & (cos_v < 0).all(1), rows & (cos_v > 0).all(1)
            assert septal.sum() > len(tri) / 3 and free_wall.sum() > len(tri) / 3
            assert (outward[free_wall] > 0).all() and (outward[septal] < 0).all()
        else:
            assert (outward > 0).all()
        mesh = to_polydata(vertices, tri)
        assert mesh.n_open_edges == n_v
        non_manifold = mesh.extract_feature_edges(boundary_edges=False, feature_edges=False,
                                                  manifold_edges=False, non_manifold_edges=True)
        assert non_manifold.n_cells == 0
        assert self_intersecting_pairs(vertices, tri) == 0


def test_self_intersection_check_detects_a_fold():
    vertices, tri, centre = prior_meshes(17, 33)["lv_endo"]
    axis_point = np.r_[centre[0], centre[1], vertices[200, 2]]  # on the LV long axis at the vertex's height
    folded = vertices.copy()
    folded[200] = axis_point - 1.5 * (vertices[200] - axis_point)  # pulled through the opposite wall
    assert self_intersecting_pairs(folded, tri) > 0


def test_topology_is_fixed_and_grid_edges_match_the_mesh():
    for surface in SURFACES:
        assert torch.equal(faces(surface, 17, 33), faces(surface, 17, 33))
        mesh_edges = {tuple(e) for e in unique_edges(faces(surface, 17, 33).numpy())[0].tolist()}
        grid = {tuple(e) for e in torch.sort(grid_edges(surface, 17, 33), 1).values.tolist()}
        assert grid <= mesh_edges  # the smoothness stencil uses mesh edges only


def test_height_increment_bounds_known_answer():
    from ndm.model.primitive import height_increment_bounds

    u = torch.tensor([-math.pi / 2, -math.pi / 4, 0.0, math.pi / 6], dtype=torch.float64)
    lower, upper = height_increment_bounds(u, margin=0.9)
    assert upper[0].item() == pytest.approx(0.0, abs=1e-12)  # a3 may not rise next to the apex pole
    assert upper[1].item() == pytest.approx(0.9 * math.log(1 + math.pi / 4))  # du cot(pi/4) = pi/4
    assert math.isinf(upper[2]) and upper[2] > 0  # u_k >= 0: rising a3 never folds
    assert math.isinf(lower[0]) and math.isinf(lower[1]) and lower[0] < 0  # u_{k+1} <= 0: falling never folds
    assert lower[2].item() == pytest.approx(-0.9 * math.log(1 + math.pi / 6 * math.sqrt(3)))


def test_monotone_height_keeps_harmless_and_small_increments():
    from ndm.model.primitive import height_increment_bounds, monotone_height

    u = grid_uv("lv_endo", 50, 3)[0]
    bounds = [b.float() for b in height_increment_bounds(u)]
    assert torch.equal(monotone_height(torch.zeros(2, 50), *bounds), torch.zeros(2, 50))
    falling_below_equator = (-2.0 * u).clamp(min=0)[None]  # a3 shrinking toward the equator, then constant
    assert torch.allclose(monotone_height(falling_below_equator, *bounds), falling_below_equator, atol=1e-4)
    rising_above_equator = (3.0 * u).clamp(min=0)[None]
    assert torch.allclose(monotone_height(rising_above_equator, *bounds), rising_above_equator, atol=1e-4)
    slow = 0.05 * torch.sin(3 * u)[None]  # slow both ways: changed only to second order by the tanh squash
    assert torch.allclose(monotone_height(slow, *bounds), slow, atol=2e-3)


def random_head_params(surface: str, scale: float, batch: int, seed: int, keep_prior=()):
    """The primitive of ``surface`` for random unbounded head outputs (std ``scale``) of every head."""
    heads = NDM(NDMConfig()).heads[surface]
    gen = torch.Generator().manual_seed(seed)
    raw = {name: scale * torch.randn(batch, width, generator=gen)
           for name, width in heads.raw_sizes().items() if name not in keep_prior}
    return heads.assemble(raw, torch.zeros(batch, 1))


@pytest.mark.parametrize("surface", SURFACES)
@pytest.mark.parametrize("scale", [3.0, 30.0])
def test_row_height_is_strictly_increasing_for_any_head_output(surface, scale):
    """h(u) = a0 a3(u) sin u strictly increasing at 2,001 samples of u (finer than the 50 knots), even for
    saturated outputs that would fold an unconstrained a3 (the fold seen on sub-017: a3 1.48 -> 0.68)."""
    params = random_head_params(surface, scale, batch=32, seed=1)
    u = torch.linspace(*NDMConfig().u_range(surface), 2001)
    height = params.a0[:, None] * interpolate_knots(params.a3, params.u_knots, u) * torch.sin(u)
    assert (torch.diff(height, dim=1) > 0).all()
    assert params.a3.max() - params.a3.min() > 0.5  # a3 still varies widely along u and across subjects
    # rows of the mesh too (z is constant along a row in the local frame)
    n_u, n_v = 20, 40
    ug, vg = grid_uv(surface, n_u, n_v, NDMConfig().u_range(surface))
    local = superquadric_points(replace_pose(params), ug, vg)
    rows = local[:, 1:, 2].reshape(32, n_u - 1, n_v)
    assert (rows.std(dim=2) < 1e-5).all() and (torch.diff(rows[:, :, 0], dim=1) > 0).all()
    assert (rows[:, 0, 0] > local[:, 0, 2]).all()  # first row above the apex pole


def replace_pose(params: PrimitiveParams) -> PrimitiveParams:
    from dataclasses import replace

    b = params.a0.shape[0]
    return replace(params, centre=torch.zeros(b, 3), quaternion=torch.tensor([[1.0, 0.0, 0.0, 0.0]]).expand(b, 4))


@pytest.mark.parametrize("surface, keep_prior", [("lv_endo", ()), ("lv_epi", ()), ("rv", ("a1", "a2"))])
@pytest.mark.parametrize("n_u, n_v", [(20, 40), (17, 33)])
def test_primitive_of_random_large_head_outputs_has_no_self_intersection(surface, keep_prior, n_u, n_v):
    """SI exactly 0 on the posed primitive (no flow) for random saturated head outputs. RV: a1, a2 stay at
    their prior; a2 varying fast relative to a1 from row to row can still cross the strip at the crescent's
    horns (a cusp), see docs/architecture.md."""
    from ndm.evaluate.metrics import self_intersection

    params = random_head_params(surface, 3.0, batch=4, seed=2, keep_prior=keep_prior)
    u, v = grid_uv(surface, n_u, n_v, NDMConfig().u_range(surface))
    vertices = superquadric_points(params, u, v).detach().numpy()
    tri = faces(surface, n_u, n_v, NDMConfig().u_range(surface)).numpy()
    for mesh in vertices:
        assert self_intersection(mesh, tri) == 0.0


def test_the_three_surfaces_sampled_as_one_batch_equal_each_alone():
    """``NDM._primitives`` samples the LV endocardium, LV epicardium and the RV (own u ranges and knots, RV septal
    scale) as one batch; each surface must equal its own ``superquadric_points``, and gradients reach every part."""
    model = NDM(NDMConfig())
    params = {s: random_head_params(s, 1.0, batch=2, seed=i) for i, s in enumerate(SURFACES)}
    for p in params.values():
        p.a1.requires_grad_(True)
    grids = {s: [12, 24] for s in SURFACES}  # as a YAML config gives them
    together = model._primitives(params, grids)
    for s in SURFACES:
        alone = superquadric_points(params[s], *grid_uv(s, 12, 24, model.config.u_range(s)))
        torch.testing.assert_close(together[s], alone, rtol=1e-6, atol=1e-6)
    grads = torch.autograd.grad(sum(t.square().sum() for t in together.values()), [params[s].a1 for s in SURFACES])
    assert all(torch.count_nonzero(g) for g in grads)


def test_interpolation_on_one_grid_per_sample_equals_each_sample_alone():
    """Knots (B, U) and u (B, n) of two different ranges: each row of (B, F, U) values is interpolated on its own."""
    values = torch.randn(2, 3, 5, dtype=torch.float64)
    knots = torch.stack([torch.linspace(-1.0, 1.0, 5), torch.linspace(-1.5, 0.5, 5)]).double()
    u = torch.stack([torch.linspace(-1.2, 1.2, 9), torch.linspace(-1.5, 0.7, 9)]).double()
    together = interpolate_knots(values, knots, u)
    for b in range(2):
        torch.testing.assert_close(together[b], interpolate_knots(values[b], knots[b], u[b]))
    torch.testing.assert_close(together[1, :, 0], values[1, :, 0])  # u at the first knot: its value
