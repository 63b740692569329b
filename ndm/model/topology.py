"""The (u, v) grid of a primitive and its fixed triangulation (one grid, used everywhere).

u is the latitude-like parameter (rows, -pi/2 = apex), v the periodic longitude (columns,
v_j = 2 pi j / n_v, no duplicated seam column). A row at u = -pi/2 (or +pi/2) is a pole: it is
collapsed into ONE vertex and fan-triangulated, so no face is degenerate.

Vertex order (fixed for a given resolution, the correspondence used by registration and atlases):
``[bottom pole] + rows (row-major, v fastest) + [top pole]``.

Euler characteristic V - E + F: with the default u range [-pi/2, pi/6] (apex closed, base open, like the
ground-truth surfaces) every surface is a disc, chi = 1; a range up to pi/2 closes the top pole as well
(a sphere, chi = 2). Faces are ordered
(+v, +u) so that, for the parametrisation (cos u cos v, cos u sin v, sin u), normals point OUTWARD.
"""

from __future__ import annotations

import math
from functools import lru_cache

import torch

LV_U_RANGE: tuple[float, float] = (-math.pi / 2, math.pi / 6)
RV_U_RANGE: tuple[float, float] = (-math.pi / 2, math.pi / 6)
_POLE_TOL = 1e-6


def default_u_range(surface: str) -> tuple[float, float]:
    """(u_min, u_max) in radians: from the apex to the basal cut at pi/6 (LV surfaces and RV alike)."""
    return RV_U_RANGE if surface == "rv" else LV_U_RANGE


def grid_uv(
    surface: str, n_u: int, n_v: int, u_range: tuple[float, float] | None = None
) -> tuple[torch.Tensor, torch.Tensor]:
    """u (n_u,) from u_min to u_max inclusive and v (n_v,) in [0, 2 pi), float32 radians."""
    if n_u < 2 or n_v < 3:
        raise ValueError(f"grid of {surface} needs n_u >= 2 and n_v >= 3, got ({n_u}, {n_v})")
    lo, hi = u_range or default_u_range(surface)
    u = torch.linspace(lo, hi, n_u, dtype=torch.float64).float()
    v = (torch.arange(n_v, dtype=torch.float64) * (2 * math.pi / n_v)).float()
    return u, v


def poles(u: torch.Tensor) -> tuple[bool, bool]:
    """Whether the first / last row of ``u`` is a pole (|u| = pi/2) to collapse."""
    return bool(abs(float(u[0]) + math.pi / 2) < _POLE_TOL), bool(abs(float(u[-1]) - math.pi / 2) < _POLE_TOL)


def vertex_index(n_u: int, n_v: int, bottom: bool, top: bool) -> torch.Tensor:
    """(n_u, n_v) LongTensor: the vertex of each grid node (pole rows repeat one index)."""
    rows = n_u - int(bottom) - int(top)
    idx = torch.arange(rows * n_v).reshape(rows, n_v) + int(bottom)
    parts = [torch.zeros(1, n_v, dtype=torch.long)] if bottom else []
    parts.append(idx)
    if top:
        parts.append(torch.full((1, n_v), rows * n_v + int(bottom), dtype=torch.long))
    return torch.cat(parts, 0)


def grid_index(
    surface: str, n_u: int, n_v: int, u_range: tuple[float, float] | None = None
) -> torch.Tensor:
    """(n_u, n_v) vertex index of every grid node of ``surface`` at this resolution."""
    u, _ = grid_uv(surface, n_u, n_v, u_range)
    return vertex_index(n_u, n_v, *poles(u))


def n_vertices(surface: str, n_u: int, n_v: int, u_range: tuple[float, float] | None = None) -> int:
    """Number of vertices after pole collapse."""
    return int(grid_index(surface, n_u, n_v, u_range).max()) + 1


@lru_cache(maxsize=64)
def faces(surface: str, n_u: int, n_v: int, u_range: tuple[float, float] | None = None) -> torch.Tensor:
    """(F, 3) LongTensor of outward-oriented triangles; fans at the poles, v periodic (cached: do not
    modify the returned tensor in place)."""
    idx = grid_index(surface, n_u, n_v, u_range)
    a, b = idx[:-1], idx[:-1].roll(-1, dims=1)  # (n_u-1, n_v): node (i, j), node (i, j+1)
    c, d = idx[1:], idx[1:].roll(-1, dims=1)  # node (i+1, j), node (i+1, j+1)
    tri = torch.stack([torch.stack([a, b, c], -1), torch.stack([b, d, c], -1)], 2).reshape(-1, 3)
    ok = (tri[:, 0] != tri[:, 1]) & (tri[:, 1] != tri[:, 2]) & (tri[:, 0] != tri[:, 2])
    return tri[ok].contiguous()


@lru_cache(maxsize=64)
def grid_edges(surface: str, n_u: int, n_v: int, u_range: tuple[float, float] | None = None) -> torch.Tensor:
    """(E, 2) LongTensor of the grid's neighbour pairs along u and along v (periodic), pole self-pairs
    dropped; the finite-difference stencil of the smoothness loss (cached, read-only)."""
    idx = grid_index(surface, n_u, n_v, u_range)
    along_u = torch.stack([idx[:-1].reshape(-1), idx[1:].reshape(-1)], 1)
    along_v = torch.stack([idx.reshape(-1), idx.roll(-1, dims=1).reshape(-1)], 1)
    pairs = torch.cat([along_u, along_v], 0)
    return torch.unique(pairs[pairs[:, 0] != pairs[:, 1]], dim=0)


def collapse(grid_points: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
    """(B, n_u, n_v, 3) grid samples -> (B, V, 3) vertices in the fixed order (pole rows -> column 0)."""
    bottom, top = poles(u)
    parts = [grid_points[:, :1, 0]] if bottom else []
    parts.append(grid_points[:, int(bottom) : grid_points.shape[1] - int(top)].reshape(grid_points.shape[0], -1, 3))
    if top:
        parts.append(grid_points[:, -1:, 0])
    return torch.cat(parts, 1)
