"""Cross-sections of a triangle mesh by the imaging planes, differentiable in the mesh's vertices.

A mesh cut by a plane is a set of polylines: one point on every edge whose two ends lie on either side,
``p = a + t (b - a)`` with ``t = d_a / (d_a - d_b)`` (d the signed distances to the plane), a smooth function of
the vertices while the edge keeps crossing. Comparing those points with a slice's contour points is what a
reader of the images compares: the mesh's outline in each slice against the drawn one. The distance of the
contour points to the mesh (``ndm.geometry.differentiable.point_to_mesh``) misses an outline that runs on past the
contour (a horn's tip beyond the drawn corner, a sheet between two contours); the distance of the section points
to the contour catches it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch


def mesh_edges(faces: torch.Tensor) -> torch.Tensor:
    """(E, 2) long, the undirected edges of the triangles ``faces`` (F, 3), each once, smaller index first."""
    pairs = torch.cat([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]], 0)
    return torch.unique(pairs.sort(1).values, dim=0)


def fit_planes(points: torch.Tensor, plane_of: torch.Tensor, n_planes: int,
               min_points: int = 3, flatness: float = 1.0e-2) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """The least-squares plane of each slice's points: unit normals (P, 3), offsets (P,) (``n . x = offset`` on
    the plane) and a (P,) bool of the planes that are usable: at least ``min_points`` points that span a plane
    (second principal spread above ``flatness`` times the first) and lie in it (third below ``flatness`` times
    the first; a contour that is not planar is no slice). ``points`` (M, 3), ``plane_of`` (M,) long in [0, P)."""
    normals = points.new_zeros(n_planes, 3)
    offsets = points.new_zeros(n_planes)
    usable = torch.zeros(n_planes, dtype=torch.bool)
    for k in range(n_planes):
        group = points[plane_of == k]
        if len(group) < min_points:
            continue
        centre = group.mean(0)
        spread, axes = torch.linalg.eigh((group - centre).T @ (group - centre) / len(group))  # ascending
        if spread[1] > flatness * spread[2] and spread[0] < flatness * spread[2]:
            normals[k], offsets[k], usable[k] = axes[:, 0], axes[:, 0] @ centre, True
    return normals, offsets, usable


def section_points(vertices: torch.Tensor, edges: torch.Tensor, normals: torch.Tensor,
                   offsets: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Where the planes (``normals`` (K, 3), ``offsets`` (K,)) cut the mesh's ``edges`` (E, 2) of ``vertices``
    (V, 3): the (Q, 3) points, differentiable in the vertices, and the (Q,) index of the plane of each. An edge
    with an end exactly on a plane does not count (its neighbours' crossings bound the outline there)."""
    signed = vertices @ normals.T - offsets  # (V, K)
    start, end = signed[edges[:, 0]], signed[edges[:, 1]]  # (E, K)
    edge, plane = torch.nonzero(start * end < 0, as_tuple=True)
    d_a, d_b = start[edge, plane], end[edge, plane]
    a, b = vertices[edges[edge, 0]], vertices[edges[edge, 1]]
    return a + (d_a / (d_a - d_b))[:, None] * (b - a), plane


def contour_spacing(points: torch.Tensor, plane_of: torch.Tensor, n_planes: int, min_points: int = 3) -> torch.Tensor:
    """(P,) the sampling step of each slice's contour: the upper quartile of the distances between consecutive
    points of the slice (``points`` (M, 3) in drawing order, ``plane_of`` (M,) in [0, P)); inf for a slice with
    fewer than ``min_points`` points. Along the drawing order, not to the nearest neighbour, and the upper
    quartile, not the median: a contour cut from a mesh alternates short and long steps (edge crossings close
    together and far apart), while the few jumps of a contour drawn in pieces stay above it."""
    spacing = torch.full((n_planes,), float("inf"), dtype=points.dtype)
    for k in range(n_planes):
        group = points[plane_of == k]
        if len(group) >= min_points:
            spacing[k] = torch.quantile((group[1:] - group[:-1]).norm(dim=1), 0.75)
    return spacing


@dataclass(frozen=True)
class Contours:
    """The drawn contours of one surface as segments between its points (indices into the (M, 3) points, which
    may move in-plane: slice shifts).

    segments: (S, 2) long, each segment's two point indices (equal for a point alone);
    by_plane: (P, L) long, the segments of each slice, padded; in_plane: (P, L) bool, the real entries;
    closed: (P,) bool, the slice's contour has no open end.
    """

    segments: torch.Tensor
    by_plane: torch.Tensor
    in_plane: torch.Tensor
    closed: torch.Tensor


def contour_segments(points: torch.Tensor, plane_of: torch.Tensor, spacing: torch.Tensor,
                     longest: float = 2.5) -> Contours:
    """The contours through ``points`` (M, 3), in drawing order, of the slices ``plane_of`` (M,) in [0, P).

    Segments: each two consecutive points of one slice at most ``longest`` sampling steps (``spacing`` (P,))
    apart, each end of such a run joined to the nearest other run end within that distance (a loop's last point to
    its first; a free wall's end to the septum's at a horn), and every point as a segment of length 0 (a contour
    given in no order is still its points). A slice's contour is closed when no run end is left unjoined: it
    encloses a region (an SAX contour), where an open one (a long-axis contour ending at the valves, a contour
    drawn in part) may end anywhere along the surface's outline."""
    order = torch.arange(len(points))
    pairs = [torch.stack([order, order], 1)]
    closed = torch.zeros(len(spacing), dtype=torch.bool)
    for k in torch.unique(plane_of).tolist():
        index = order[plane_of == k]
        reach = longest * float(spacing[k])
        if not math.isfinite(reach):
            continue
        steps = (points[index[1:]] - points[index[:-1]]).norm(dim=1) <= reach
        pairs.append(torch.stack([index[:-1][steps], index[1:][steps]], 1))
        breaks = torch.nonzero(~steps).flatten().tolist()
        runs = list(zip([0] + [b + 1 for b in breaks], breaks + [len(index) - 1]))  # (first, last) positions
        ends = [(int(index[i]), run) for run, bounds in enumerate(runs) for i in bounds]
        joined = set()
        for position, (i, run) in enumerate(ends):  # each run end to the nearest other run end within reach
            near = [(float((points[i] - points[j]).norm()), j) for q, (j, r) in enumerate(ends)
                    if q != position and (r != run or runs[run][1] - runs[run][0] >= 2)]
            near = [pair for pair in near if pair[0] <= reach]
            if near:
                joined.add(tuple(sorted((i, min(near)[1]))))
        linked = {i for pair in joined for i in pair}
        closed[k] = len(index) >= 3 and all(i in linked for i, _ in ends)
        if joined:
            pairs.append(torch.tensor(sorted(joined)))
    segments = torch.cat(pairs)
    plane = plane_of[segments[:, 0]]
    width = int(torch.bincount(plane, minlength=len(spacing)).max())
    by_plane = torch.zeros(len(spacing), width, dtype=torch.long)
    in_plane = torch.zeros(len(spacing), width, dtype=torch.bool)
    for k in range(len(spacing)):
        members = torch.nonzero(plane == k).flatten()
        by_plane[k, :len(members)], in_plane[k, :len(members)] = members, True
    return Contours(segments, by_plane, in_plane, closed)


def _to_segments(p: torch.Tensor, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """The closest point to ``p`` on each segment [a, b] (all (..., 3), broadcast; a == b: the point a)."""
    ab = b - a
    length2 = (ab * ab).sum(-1)
    t = ((p - a) * ab).sum(-1) / torch.where(length2 > 0, length2, torch.ones_like(length2))
    return a + t.clamp(0, 1)[..., None] * ab


def section_excess(vertices: torch.Tensor, edges: torch.Tensor, points: torch.Tensor, contours: Contours,
                   normals: torch.Tensor, offsets: torch.Tensor, tolerance: torch.Tensor) -> torch.Tensor:
    """How far the mesh's outline in each slice runs off that slice's contour: the mean, over the points where
    the planes (``normals`` (P, 3), ``offsets`` (P,)) with a finite ``tolerance`` (P,) and a contour cut the
    mesh, of max(0, d - tolerance), d the distance to the nearest segment of that slice's contour
    (``contours`` through ``points`` (M, 3); the points' units). An outline that overshoots a corner or a
    contour's end pays for every unit beyond the tolerance (so an open contour, which may stop anywhere along the
    surface, is best given an infinite tolerance: ``Contours.closed``). 0 when no such plane cuts the mesh.
    Differentiable in ``vertices`` (V, 3) and ``points``; the nearest segment is chosen without gradient."""
    planes = torch.nonzero(contours.in_plane.any(1) & tolerance.isfinite()).flatten()
    if len(planes) == 0:
        return vertices.new_zeros(())
    cut, which = section_points(vertices, edges, normals[planes], offsets[planes])
    if len(cut) == 0:
        return vertices.new_zeros(())
    plane = planes[which]
    start, end = points[contours.segments[:, 0]], points[contours.segments[:, 1]]
    with torch.no_grad():
        candidates = contours.by_plane[plane]  # (Q, L)
        gap = (cut[:, None] - _to_segments(cut[:, None], start[candidates], end[candidates])).norm(dim=-1)
        gap.masked_fill_(~contours.in_plane[plane], float("inf"))
        nearest = candidates.gather(1, gap.argmin(1, keepdim=True))[:, 0]
    distance = (cut - _to_segments(cut, start[nearest], end[nearest])).norm(dim=1)
    return (distance - tolerance[plane]).clamp(min=0).mean()
