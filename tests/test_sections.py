"""Cross-sections of meshes by slice planes: exact cuts of flat and spherical meshes, fitted planes, and the
section-to-contour distance with known values and gradients."""

from __future__ import annotations

import math

import numpy as np
import pytest
import pyvista as pv
import torch

from ndm.geometry.sections import contour_segments, contour_spacing, fit_planes, mesh_edges, section_excess, \
    section_points

SQUARE = torch.tensor([[0, 1, 2], [0, 2, 3]])


def vertical_square(n: int = 11) -> tuple[torch.Tensor, torch.Tensor]:
    """An n x n vertex grid on the unit square in the plane y = 0 (x, z in [0, 1]), two triangles a cell."""
    x, z = torch.meshgrid(torch.linspace(0, 1, n, dtype=torch.float64), torch.linspace(0, 1, n, dtype=torch.float64),
                          indexing="ij")
    vertices = torch.stack([x.flatten(), torch.zeros(n * n, dtype=torch.float64), z.flatten()], 1)
    index = torch.arange(n * n).reshape(n, n)
    a, b, c, d = index[:-1, :-1].flatten(), index[1:, :-1].flatten(), index[1:, 1:].flatten(), index[:-1, 1:].flatten()
    return vertices, torch.cat([torch.stack([a, b, c], 1), torch.stack([a, c, d], 1)])


def test_mesh_edges_of_two_triangles():
    assert mesh_edges(SQUARE).tolist() == [[0, 1], [0, 2], [0, 3], [1, 2], [2, 3]]


def test_fit_planes_finds_a_tilted_plane_and_refuses_lines_and_blobs():
    """Plane 0: points on n . x = 0.7 with n = (1, 2, 2) / 3; plane 1: a straight line; plane 2: a ball; plane 3:
    two points."""
    g = torch.Generator().manual_seed(0)
    n = torch.tensor([1.0, 2.0, 2.0], dtype=torch.float64) / 3
    e1 = torch.tensor([2.0, -1.0, 0.0], dtype=torch.float64) / math.sqrt(5)
    e2 = torch.linalg.cross(n, e1)
    st = torch.rand(50, 2, generator=g, dtype=torch.float64)
    on_plane = 0.7 * n + st[:, :1] * e1 + st[:, 1:] * e2
    line = torch.rand(20, 1, generator=g, dtype=torch.float64) * torch.tensor([[1.0, 1.0, 0.0]], dtype=torch.float64)
    ball = torch.randn(40, 3, generator=g, dtype=torch.float64)
    pair = torch.zeros(2, 3, dtype=torch.float64)
    points = torch.cat([on_plane, line, ball, pair])
    plane_of = torch.repeat_interleave(torch.arange(4), torch.tensor([50, 20, 40, 2]))
    normals, offsets, usable = fit_planes(points, plane_of, 4)
    assert usable.tolist() == [True, False, False, False]
    sign = torch.sign(normals[0] @ n)
    torch.testing.assert_close(sign * normals[0], n, atol=1e-9, rtol=0)
    assert float(sign * offsets[0]) == pytest.approx(0.7, abs=1e-9)


def test_a_horizontal_plane_cuts_a_vertical_square_along_a_segment():
    """z = 0.33 cuts each of the 10 columns of cells of the 11 x 11 grid on its vertical edges and diagonals: every
    cut point lies on y = 0, z = 0.33, and the cut spans x in [0, 1]."""
    vertices, faces = vertical_square()
    cut, plane = section_points(vertices, mesh_edges(faces), torch.tensor([[0.0, 0.0, 1.0]], dtype=torch.float64),
                                torch.tensor([0.33], dtype=torch.float64))
    assert len(cut) == 11 + 10  # 11 vertical edges, 10 diagonals
    assert plane.eq(0).all()
    torch.testing.assert_close(cut[:, 2], torch.full((21,), 0.33, dtype=torch.float64), atol=1e-12, rtol=0)
    assert cut[:, 1].abs().max() == 0
    assert float(cut[:, 0].min()) == 0.0 and float(cut[:, 0].max()) == 1.0


def test_a_sphere_section_is_the_circle_of_the_cut_to_the_chord_error():
    """The unit sphere cut at z = 0.5: every cut point has z = 0.5 exactly and lies on the circle of radius
    sqrt(3) / 2, inside it by at most the chord error of the mesh's edges."""
    sphere = pv.Sphere(radius=1.0, theta_resolution=120, phi_resolution=120)
    vertices = torch.tensor(sphere.points, dtype=torch.float64)
    faces = torch.tensor(sphere.regular_faces, dtype=torch.long)
    cut, _ = section_points(vertices, mesh_edges(faces), torch.tensor([[0.0, 0.0, 1.0]], dtype=torch.float64),
                            torch.tensor([0.5], dtype=torch.float64))
    torch.testing.assert_close(cut[:, 2], torch.full((len(cut),), 0.5, dtype=torch.float64), atol=1e-12, rtol=0)
    radius = cut[:, :2].norm(dim=1)
    assert float(radius.max()) <= math.sqrt(3) / 2 + 1e-12
    assert float(radius.min()) >= math.sqrt(3) / 2 - 2e-3  # edges ~0.026 long: sagitta below 1e-3


def test_contour_spacing_is_the_sampling_step():
    """Points every 0.1 along a line (plane 0) and every 0.25 around a circle's quarter (plane 1); two points
    (plane 2) are too few."""
    line = torch.stack([torch.arange(11, dtype=torch.float64) / 10, torch.zeros(11, dtype=torch.float64),
                        torch.zeros(11, dtype=torch.float64)], 1)
    angle = torch.arange(7, dtype=torch.float64) * 0.25
    arc = torch.stack([angle.cos(), angle.sin(), torch.ones_like(angle)], 1)
    points = torch.cat([line, arc, torch.zeros(2, 3, dtype=torch.float64)])
    plane_of = torch.repeat_interleave(torch.arange(3), torch.tensor([11, 7, 2]))
    spacing = contour_spacing(points, plane_of, 3)
    assert float(spacing[0]) == pytest.approx(0.1, abs=1e-12)
    assert float(spacing[1]) == pytest.approx(2 * math.sin(0.125), abs=1e-12)  # the chord of 0.25 rad
    assert spacing[2] == float("inf")


def test_contour_segments_join_consecutive_points_of_a_slice_only():
    """Plane 0: five points 0.1 apart in order, then a jump of 1.0 to a sixth; plane 1: five points 0.1 apart.
    Joined: 0-1, ..., 3-4 and 6-7, ..., 9-10 (not 4-5, the jump, nor 5-6, across slices); each point also alone;
    both contours are open (their ends 0.4 and more apart)."""
    x = torch.tensor([0.0, 0.1, 0.2, 0.3, 0.4, 1.4, 0.0, 0.1, 0.2, 0.3, 0.4], dtype=torch.float64)
    points = torch.stack([x, torch.zeros_like(x), torch.zeros_like(x)], 1)
    plane_of = torch.tensor([0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 1])
    contours = contour_segments(points, plane_of, contour_spacing(points, plane_of, 2))
    joined = {tuple(pair) for pair in contours.segments.tolist() if pair[0] != pair[1]}
    assert joined == {(0, 1), (1, 2), (2, 3), (3, 4), (6, 7), (7, 8), (8, 9), (9, 10)}
    assert sorted(pair[0] for pair in contours.segments.tolist() if pair[0] == pair[1]) == list(range(11))
    assert contours.closed.tolist() == [False, False]
    for k in range(2):  # the table of each slice's segments holds exactly that slice's
        listed = contours.by_plane[k][contours.in_plane[k]]
        assert set(listed.tolist()) == set(torch.nonzero(plane_of[contours.segments[:, 0]] == k).flatten().tolist())


def test_closed_contours_are_loops_and_runs_meeting_at_both_ends():
    """Plane 0: 12 points around a circle (a loop: its last point joins its first); plane 1: a U of 7 of them
    (its ends far apart: open); plane 2: a crescent drawn as two runs, an outer half circle from (1, 0) to
    (-1, 0), then a flat inner arc from (0.9, 0.05) to (-0.9, 0.05), whose ends meet the outer's pairwise (an
    RV's free wall and septum at the horns): closed, both horns joined, the jump between the runs not."""
    angle = torch.arange(12, dtype=torch.float64) * (2 * math.pi / 12)
    loop = torch.stack([angle.cos(), angle.sin(), torch.zeros_like(angle)], 1)
    half = torch.arange(7, dtype=torch.float64) * (math.pi / 6)
    outer = torch.stack([half.cos(), half.sin(), torch.zeros_like(half)], 1)
    flat = torch.linspace(0.9, -0.9, 7, dtype=torch.float64)
    inner = torch.stack([flat, torch.full_like(flat, 0.05), torch.zeros_like(flat)], 1)
    points = torch.cat([loop, loop[3:10], outer, inner])
    plane_of = torch.repeat_interleave(torch.arange(3), torch.tensor([12, 7, 14]))
    contours = contour_segments(points, plane_of, contour_spacing(points, plane_of, 3))
    assert contours.closed.tolist() == [True, False, True]
    joined = {tuple(pair) for pair in contours.segments.tolist()}
    first = 12 + 7  # the outer arc's first point; the inner arc's starts at first + 7
    assert (0, 11) in joined and (12, 18) not in joined
    assert {(first, first + 7), (first + 6, first + 13)} <= joined and (first + 6, first + 7) not in joined


def square_and_contour(delta: float, length: float = 1.0):
    """The 11 x 11 vertical square (y = 0); a contour along y = delta on z = 0.45, points every 0.1 for x in
    [0, length], in order; and decoy points on the cut itself that belong to plane 1 (no finite tolerance)."""
    vertices, faces = vertical_square()
    x = torch.arange(round(10 * length) + 1, dtype=torch.float64) / 10
    contour = torch.stack([x, torch.full_like(x, delta), torch.full_like(x, 0.45)], 1)
    decoy = torch.stack([x, torch.zeros_like(x), torch.full_like(x, 0.45)], 1)
    points = torch.cat([contour, decoy])
    plane_of = torch.cat([torch.zeros(len(x), dtype=torch.long), torch.ones(len(x), dtype=torch.long)])
    normals = torch.tensor([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0]], dtype=torch.float64)
    offsets = torch.tensor([0.45, 0.0], dtype=torch.float64)
    contours = contour_segments(points, plane_of, contour_spacing(points, plane_of, 2))
    return vertices.requires_grad_(True), mesh_edges(faces), points, contours, normals, offsets


def test_section_excess_is_the_in_plane_offset_beyond_the_tolerance():
    """The square's cut (y = 0) lies 0.05 from the contour's polyline (y = 0.05) everywhere, between its samples
    too: with tolerance 0 the excess is 0.05, with 0.02 it is 0.03, with 0.06 nothing; the decoys of plane 1
    never count; the gradient moves the cut towards the contour (descent raises y)."""
    vertices, edges, points, contours, normals, offsets = square_and_contour(0.05)
    for tol, expected in [(0.0, 0.05), (0.02, 0.03), (0.06, 0.0)]:
        tolerance = torch.tensor([tol, float("inf")], dtype=torch.float64)
        excess = section_excess(vertices, edges, points, contours, normals, offsets, tolerance)
        assert float(excess.detach()) == pytest.approx(expected, abs=1e-12)
    tolerance = torch.tensor([0.0, float("inf")], dtype=torch.float64)
    section_excess(vertices, edges, points, contours, normals, offsets, tolerance).backward()
    assert float(vertices.grad[:, 1].min()) < 0 and float(vertices.grad[:, 1].max()) <= 0


def test_section_excess_pays_for_an_outline_past_the_contour_end():
    """A contour on the cut itself (delta 0) that stops at x = 0.5, tolerance 0.001: the cut's points at
    x > 0.501 (on the vertical edges and diagonals) pay x - 0.501, their distance to the contour's end less the
    tolerance; those before it nothing; the gradient reaches only the vertices of the edges beyond the end."""
    vertices, edges, points, contours, normals, offsets = square_and_contour(0.0, length=0.5)
    tolerance = torch.tensor([0.001, float("inf")], dtype=torch.float64)
    excess = section_excess(vertices, edges, points, contours, normals, offsets, tolerance)
    cut, _ = section_points(vertices.detach(), edges, normals[:1], offsets[:1])
    expected = (cut[:, 0] - 0.501).clamp(min=0).mean()
    assert float(excess.detach()) == pytest.approx(float(expected), abs=1e-12) and float(expected) > 0.1
    excess.backward()
    pulled = vertices.grad.norm(dim=1) > 0
    assert bool(pulled.any()) and bool((vertices.detach()[pulled, 0] >= 0.5).all())


def test_no_plane_with_points_gives_zero():
    vertices, edges, points, contours, normals, offsets = square_and_contour(0.05)
    tolerance = torch.full((2,), float("inf"), dtype=torch.float64)
    assert float(section_excess(vertices, edges, points, contours, normals, offsets, tolerance)) == 0.0


def sphere_contour(radius: float, z: float, shift: float = 0.0):
    """A pyvista sphere (radius ``radius``, moved by ``shift`` along x) as tensors, and the ordered points of its
    cut by z = ``z`` from pyvista's own slice (``strip``: one polyline in drawing order)."""
    sphere = pv.Sphere(radius=radius, theta_resolution=90, phi_resolution=90)
    cut = sphere.slice(normal=(0, 0, 1), origin=(0, 0, z)).strip()
    loop = torch.tensor(np.asarray(cut.points)[cut.lines[1:1 + cut.lines[0]]], dtype=torch.float64)
    vertices = torch.tensor(sphere.points, dtype=torch.float64) + torch.tensor([shift, 0.0, 0.0], dtype=torch.float64)
    return vertices, mesh_edges(torch.tensor(sphere.regular_faces, dtype=torch.long)), loop


def test_the_outline_of_a_mesh_is_its_slice_and_a_shifted_one_is_off_by_two_over_pi_of_the_shift():
    """Against pyvista's slice of the same sphere at z = 0.3 the outline is the contour itself (excess 0 to
    rounding; the loop is closed); moved by delta = 0.02 along x, each outline point p lies | |p - c| - r' | from
    the contour's circle (radius r', centre c), whose mean over the circle is (2 / pi) delta to first order."""
    vertices, edges, loop = sphere_contour(1.0, 0.3)
    plane_of = torch.zeros(len(loop), dtype=torch.long)
    contours = contour_segments(loop, plane_of, contour_spacing(loop, plane_of, 1))
    assert contours.closed.tolist() == [True]
    normal, offset, zero = (torch.tensor([[0.0, 0.0, 1.0]], dtype=torch.float64),
                            torch.tensor([0.3], dtype=torch.float64), torch.zeros(1, dtype=torch.float64))
    assert float(section_excess(vertices, edges, loop, contours, normal, offset, zero)) < 1e-6  # float32 slice
    delta = 0.02
    moved, _, _ = sphere_contour(1.0, 0.3, shift=delta)
    excess = float(section_excess(moved, edges, loop, contours, normal, offset, zero))
    assert excess == pytest.approx(2 / math.pi * delta, rel=0.05)


def test_an_outline_outside_a_closed_contour_pays_the_radial_gap_and_is_pulled_in():
    """The unit sphere's outline at z = 0.3 (a circle of radius sqrt(0.91)) against the closed contour of a
    sphere of radius 0.9 cut there (radius sqrt(0.72)): the excess is the gap of the radii (to the chords'
    sagitta), and descending its gradient moves the cut's vertices towards the axis."""
    vertices, edges, _ = sphere_contour(1.0, 0.3)
    _, _, loop = sphere_contour(0.9, 0.3)
    plane_of = torch.zeros(len(loop), dtype=torch.long)
    contours = contour_segments(loop, plane_of, contour_spacing(loop, plane_of, 1))
    assert contours.closed.tolist() == [True]
    vertices.requires_grad_(True)
    excess = section_excess(vertices, edges, loop, contours, torch.tensor([[0.0, 0.0, 1.0]], dtype=torch.float64),
                            torch.tensor([0.3], dtype=torch.float64), torch.zeros(1, dtype=torch.float64))
    assert float(excess.detach()) == pytest.approx(math.sqrt(0.91) - math.sqrt(0.72), abs=2e-3)
    excess.backward()
    moved = vertices.grad.norm(dim=1) > 0
    outward = (vertices.grad[moved, :2] * vertices.detach()[moved, :2]).sum(1)
    assert bool(moved.any()) and bool((outward > 0).all())  # the gradient points outwards: descent pulls in
