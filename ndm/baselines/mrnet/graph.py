"""Graph operators of MR-Net on the template's (u, v) triangulation: edges, normalised adjacency, the uniform
Laplacian, the coarse-to-fine upsampling of a grid, and the graph convolution itself.

A mesh of the three surfaces is one graph with three connected components (``MeshLevel``): vertex order
``lv_endo, lv_epi, rv``, each in the fixed order of ``ndm.model.topology``. Sparse matrices are
``torch.sparse_coo_tensor`` (coalesced) applied to batched features ``(B, V, C)`` by :func:`sparse_apply`.
"""

from __future__ import annotations

import torch
from torch import nn

from ndm.anatomy import SURFACES
from ndm.geometry.sections import mesh_edges
from ndm.model.topology import faces as grid_faces
from ndm.model.topology import grid_index, grid_uv, poles


def _sparse(rows: torch.Tensor, cols: torch.Tensor, values: torch.Tensor, shape: tuple[int, int]) -> torch.Tensor:
    return torch.sparse_coo_tensor(torch.stack([rows, cols]), values, shape, check_invariants=True).coalesce()


def normalised_adjacency(edges: torch.Tensor, n: int) -> torch.Tensor:
    """The symmetric normalised adjacency D^-1/2 A D^-1/2 (n, n) of the graph with ``edges`` (E, 2):
    entry (i, j) = 1 / sqrt(deg i deg j) for every edge, 0 elsewhere (no self loops)."""
    rows, cols = torch.cat([edges[:, 0], edges[:, 1]]), torch.cat([edges[:, 1], edges[:, 0]])
    degree = torch.bincount(rows, minlength=n).float()
    return _sparse(rows, cols, (degree[rows] * degree[cols]).rsqrt(), (n, n))


def mean_adjacency(edges: torch.Tensor, n: int) -> torch.Tensor:
    """The row-normalised adjacency D^-1 A (n, n): ``mean_adjacency @ x`` is each vertex's neighbour mean."""
    rows, cols = torch.cat([edges[:, 0], edges[:, 1]]), torch.cat([edges[:, 1], edges[:, 0]])
    degree = torch.bincount(rows, minlength=n).float()
    return _sparse(rows, cols, 1.0 / degree[rows], (n, n))


def sparse_apply(matrix: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
    """``matrix`` (V', V) sparse times every subject's features x (B, V, C) -> (B, V', C)."""
    return vertex_major(matrix, x.transpose(0, 1)).transpose(0, 1)


def vertex_major(matrix: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
    """``matrix`` (V', V) sparse times features x (V, B, C) in vertex-major layout -> (V', B, C) (no copy of
    a contiguous x)."""
    v, b, c = x.shape
    return torch.sparse.mm(matrix, x.reshape(v, b * c)).reshape(matrix.shape[0], b, c)


def grid_upsampling(surface: str, coarse: tuple[int, int], u_range: tuple[float, float]) -> torch.Tensor:
    """Sparse (V_fine, V_coarse) bilinear interpolation in (u, v) from the grid ``coarse`` (n_u, n_v) of
    ``surface`` to the subdivided grid (2 n_u - 1, 2 n_v) over the same u range.

    Every coarse node is a fine node (weight 1); a node between two coarse nodes along u or v is their
    midpoint, a cell centre the mean of the cell's four corners (a coarse pole counts once per corner it
    occupies). On the coarse triangulation this is the midpoint subdivision of every edge (Pixel2Mesh's
    graph unpooling), except at a pole's fan, where the fine grid adds the cell centres."""
    n_u, n_v = coarse
    fine_index = grid_index(surface, 2 * n_u - 1, 2 * n_v, u_range)  # (2 n_u - 1, 2 n_v)
    coarse_index = grid_index(surface, n_u, n_v, u_range)
    r, c = torch.arange(2 * n_u - 1), torch.arange(2 * n_v)
    keep = torch.ones(2 * n_u - 1, 2 * n_v, dtype=torch.bool)  # a pole row's vertex once (column 0)
    bottom, top = poles(grid_uv(surface, 2 * n_u - 1, 2 * n_v, u_range)[0])
    if bottom:
        keep[0, 1:] = False
    if top:
        keep[-1, 1:] = False
    rows, cols = [], []
    for ra in (r // 2, (r + 1) // 2):
        for cb in (c // 2, (c + 1) // 2 % n_v):
            rows.append(fine_index[keep])
            cols.append(coarse_index[ra[:, None], cb[None, :]][keep])
    rows, cols = torch.cat(rows), torch.cat(cols)
    shape = (int(fine_index.max()) + 1, int(coarse_index.max()) + 1)
    return _sparse(rows, cols, torch.full((len(rows),), 0.25), shape)


def block_diagonal(matrices: list[torch.Tensor]) -> torch.Tensor:
    """One sparse matrix with the sparse ``matrices`` on its diagonal (one block per surface)."""
    indices, values, row0, col0 = [], [], 0, 0
    for m in matrices:
        indices.append(m.indices() + torch.tensor([[row0], [col0]]))
        values.append(m.values())
        row0, col0 = row0 + m.shape[0], col0 + m.shape[1]
    return torch.sparse_coo_tensor(torch.cat(indices, 1), torch.cat(values), (row0, col0),
                                   check_invariants=True).coalesce()


class MeshLevel(nn.Module):
    """The three surfaces' (u, v) grids at one resolution as one graph (non-persistent buffers: rebuilt from
    the grid, never saved).

    Buffers: ``adjacency`` (V, V) D^-1/2 A D^-1/2, ``neighbour_mean`` (V, V) D^-1 A, ``edges`` (E, 2),
    ``surface_of`` (V,) long index into SURFACES, ``faces_<surface>`` (F_s, 3) local to the surface and, when
    ``coarser`` is given, ``upsample`` (V, V_coarser) from the coarser level's vertices."""

    def __init__(self, grid: tuple[int, int], u_ranges: dict[str, tuple[float, float]],
                 coarser: tuple[int, int] | None = None):
        super().__init__()
        self.grid = grid
        per_surface = [grid_faces(s, *grid, u_ranges[s]) for s in SURFACES]
        self.sizes = [int(f.max()) + 1 for f in per_surface]
        offsets = torch.tensor([0, *self.sizes[:-1]]).cumsum(0)
        edges = torch.cat([mesh_edges(f) + o for f, o in zip(per_surface, offsets)])
        n = sum(self.sizes)
        for s, f in zip(SURFACES, per_surface):
            self.register_buffer(f"faces_{s}", f.clone(), persistent=False)
        self.register_buffer("edges", edges, persistent=False)
        self.register_buffer("adjacency", normalised_adjacency(edges, n), persistent=False)
        self.register_buffer("neighbour_mean", mean_adjacency(edges, n), persistent=False)
        self.register_buffer("surface_of", torch.repeat_interleave(torch.arange(len(SURFACES)),
                                                                   torch.tensor(self.sizes)), persistent=False)
        if coarser is not None:
            self.register_buffer("upsample", block_diagonal([grid_upsampling(s, coarser, u_ranges[s])
                                                             for s in SURFACES]), persistent=False)

    def faces(self, surface: str) -> torch.Tensor:
        """(F, 3) long outward triangles of ``surface``, indices local to that surface."""
        return getattr(self, f"faces_{surface}")

    def split(self, x: torch.Tensor) -> dict[str, torch.Tensor]:
        """(B, V, C) per-vertex values of the level -> surface -> (B, V_s, C)."""
        return dict(zip(SURFACES, x.split(self.sizes, dim=1)))

    def laplacian(self, x: torch.Tensor) -> torch.Tensor:
        """Uniform Laplacian coordinates (B, V, 3) of vertices x (B, V, 3): x minus its neighbours' mean."""
        return x - sparse_apply(self.neighbour_mean, x)


class GraphConv(nn.Module):
    """First-order Chebyshev graph convolution (Pixel2Mesh's and MR-Net's layer, two supports):
    y = x W_self + Â x W_neighbour + b, Â = D^-1/2 A D^-1/2 the normalised adjacency."""

    def __init__(self, c_in: int, c_out: int):
        super().__init__()
        self.self_weight = nn.Linear(c_in, c_out)
        self.neighbour_weight = nn.Linear(c_in, c_out, bias=False)

    def forward(self, x: torch.Tensor, adjacency: torch.Tensor) -> torch.Tensor:
        """x (V, B, C_in) vertex-major, adjacency (V, V) sparse -> (V, B, C_out)."""
        return self.self_weight(x) + vertex_major(adjacency, self.neighbour_weight(x))
