"""Folds of a surface after the flow: found by an exact crossing test where the mesh turned or creased against its
primitive, and repaired without moving the rest of the surface.

The continuous flow is a diffeomorphism; the chords between its samples need not be, so a mesh can fold where the
flow bends strongly between neighbouring vertices:

- **the apex cap**: each surface's apex is one vertex fanned to its first ring, which at the default 50 x 100 grid lies
  about 1 mm from it and 0.03 mm above it, and the rings after it are as close: a nearly flat cap of slivers, which a
  flow pulling toward nearby contours can fold;
- **a crease** anywhere else (an RV wall pleated near a horn, an epicardium pinched between two contours), and the
  RV's horns, whose two sheets meet at a knife edge the flow can push through itself.

The crossings are sought (``crossing_faces``) only on the faces near a suspect: a face whose normal turned against the
primitive's, an edge whose dihedral angle closed by more than ``CREASE_GAIN`` (in cosine) to below ``CREASE_COS``, an
edge sharp on the primitive already (the RV's horns, whose two sheets the flow can push through each other), or the
pole's first ``FAN_RINGS`` rings (a fan can fold without turning a face; a cap whose projection is one-to-one,
``cap_is_embedded``, is clear without that test). A fold is repaired by refilling a patch
around it from the patch's border (``refilled``: the border's least-squares affine map of the primitive, which cannot
fold it, plus the harmonic interpolation of what that map leaves on the border, so the refill meets the rest of the
surface without a step): first the apex cap up to ``MARGIN_RINGS`` beyond the fold when it lies within
``MAX_CAP_RINGS`` of the apex, widened by ``WIDENINGS``, then ``PATCH_RINGS`` rings around the crossing faces; each
with the affine map alone and with the harmonic part (``_patches``). The first refill that leaves its own patch clear
is kept (else the one that leaves fewest crossings, if fewer than were found: a turned face alone is not a fold), and
the next fold, if any, is taken from there (``MAX_REPAIRS``). Vertex correspondence is kept; a clear surface is
returned unchanged.
"""

from __future__ import annotations

import logging
from dataclasses import replace
from functools import lru_cache

import numpy as np
import scipy.sparse as sp
import torch
from scipy.sparse.linalg import spsolve

from ndm.geometry.boundary import edge_face_pairs
from ndm.geometry.intersection import crossing_faces
from ndm.geometry.sampling import face_normals
from ndm.model.ndm import NDMOutput, SurfaceOutput
from ndm.model.topology import faces as grid_faces
from ndm.model.topology import grid_uv, poles

log = logging.getLogger(__name__)

#: Rings beyond the outermost folded face that a repaired cap covers.
MARGIN_RINGS = 2
#: Rings around a patch whose positions fit the affine map of its refill.
BORDER_RINGS = 2
#: Widenings of the cap (in rings) tried after the first, when the repaired cap still crosses.
WIDENINGS = (0, 3, 6, 10)
#: A fold farther from the apex than this many rings is not a cap fold: the crease repair takes it.
MAX_CAP_RINGS = 16
#: Rings after the pole whose faces are always tested for crossings: a fan can fold without turning a face.
FAN_RINGS = 5
#: An edge is a crease where its faces' normals meet at a cosine below ``CREASE_COS`` that is at least ``CREASE_GAIN``
#: below the same faces' cosine on the primitive, or where they meet below ``CREASE_COS`` on the primitive itself (the
#: RV's horns).
CREASE_COS = 0.5
CREASE_GAIN = 0.5
#: Vertex rings around the suspects within which crossings are sought, and around the edges sharp on the primitive.
SEARCH_RINGS = 3
HORN_RINGS = 1
#: Refills at most per surface (an apex cap and two other folds).
MAX_REPAIRS = 3
#: Vertex rings around the crossing faces that a crease repair refills, tried in turn (after the caps).
PATCH_RINGS = (2, 4, 8)


def unfold(output: NDMOutput) -> NDMOutput:
    """``output`` with every fold of every subject's surfaces repaired (no gradient)."""
    return replace(output, surfaces={name: unfold_surface(name, surface) for name, surface in output.surfaces.items()})


def unfold_surface(name: str, surface: SurfaceOutput, report: bool = True) -> SurfaceOutput:
    """Surface ``name`` with every subject's folds repaired (no gradient); the same object when none folds.
    ``report``: log a warning for a fold left unrepaired (off for a caller that handles it)."""
    n_u, n_v = surface.resolution
    has_pole = poles(grid_uv(name, n_u, n_v, surface.u_range)[0])[0]
    mesh = _topology(name, n_u, n_v, tuple(surface.u_range), n_v if has_pole else 0)
    repaired = [_unfolded(v.detach().cpu().numpy().astype(np.float64),
                          p.detach().cpu().numpy().astype(np.float64), mesh, name, report)
                for v, p in zip(surface.vertices, surface.global_vertices)]
    if all(r is None for r in repaired):
        return surface
    vertices = torch.stack([v if r is None else torch.as_tensor(r, dtype=v.dtype, device=v.device)
                            for v, r in zip(surface.vertices.detach(), repaired)])
    return replace(surface, vertices=vertices)


@lru_cache(maxsize=16)
def _topology(surface: str, n_u: int, n_v: int, u_range: tuple[float, float], pole_ring: int) -> "_MeshTopology":
    """The guard's view of one grid (cached: the grid's triangulation is fixed)."""
    return _MeshTopology(grid_faces(surface, n_u, n_v, u_range).numpy(), pole_ring)


class _MeshTopology:
    """What the guard needs of a grid triangulation: its faces (F, 3), the face pair of every interior edge, the
    vertex adjacency and graph Laplacian (V, V), and the ring length ``n_v`` after the pole at vertex 0 (0: no
    pole)."""

    def __init__(self, faces: np.ndarray, n_v: int):
        self.faces, self.n_v = faces.astype(np.int64), n_v
        self.face_pairs = edge_face_pairs(self.faces)  # (E_interior, 2)
        n = self.n_vertices = int(faces.max()) + 1
        self.vertex_ring = np.r_[0, np.arange(n - 1) // n_v + 1] if n_v else np.zeros(n, dtype=np.int64)
        self.face_ring = self.vertex_ring[self.faces].max(axis=1)  # the ring of a face's farthest vertex
        self.cap = self.vertex_ring <= FAN_RINGS if n_v else np.zeros(n, dtype=bool)  # the cap the guard always tests
        self.cap_faces = self.faces[self.cap[self.faces].any(axis=1)]  # (F_cap, 3), a disc about the pole
        bounded = n_v and n >= 1 + (FAN_RINGS + 1) * n_v
        self.cap_border = 1 + FAN_RINGS * n_v + np.arange(n_v) if bounded else None  # (n_v,) its border, in order
        undirected = np.sort(self.faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
        self.edges = np.unique(undirected, axis=0)  # (E, 2), i < j
        i, j = self.edges.T
        adjacency = sp.coo_matrix((np.ones(len(i)), (i, j)), shape=(n, n)).tocsr()
        self.adjacency = ((adjacency + adjacency.T) > 0).astype(np.float64).tocsr()

    def laplacian(self, positions: np.ndarray) -> sp.csr_matrix:
        """(V, V) graph Laplacian with edge weights 1 / length^2 at ``positions`` (V, 3): on a grid of unequal
        spacings (the rings near a pole are far shorter around than apart) it approximates the Laplacian in space,
        where uniform weights would carry a pattern on a ring inward to the pole undamped."""
        i, j = self.edges.T
        w = 1.0 / np.maximum(np.sum((positions[i] - positions[j]) ** 2, axis=1), 1e-300)
        weights = sp.coo_matrix((np.r_[w, w], (np.r_[i, j], np.r_[j, i])), shape=(self.n_vertices,) * 2).tocsr()
        return (sp.diags(np.asarray(weights.sum(axis=1)).ravel()) - weights).tocsr()

    def grow(self, vertex_mask: np.ndarray, rings: int) -> np.ndarray:
        """(V,) bool: ``vertex_mask`` and its neighbours up to ``rings`` edges away."""
        mask = vertex_mask.copy()
        for _ in range(rings):
            mask |= (self.adjacency @ mask.astype(np.float64)) > 0
        return mask

    def faces_within(self, vertex_mask: np.ndarray) -> np.ndarray:
        """(F,) bool: the faces with a vertex in ``vertex_mask``."""
        return vertex_mask[self.faces].any(axis=1)

    def vertices_of(self, face_mask: np.ndarray) -> np.ndarray:
        """(V,) bool: the vertices of the faces in ``face_mask``."""
        mask = np.zeros(self.n_vertices, dtype=bool)
        mask[self.faces[face_mask].ravel()] = True
        return mask


def _unit_normals(positions: np.ndarray, mesh: _MeshTopology) -> np.ndarray:
    """(F, 3) unit normals of the faces at ``positions`` (V, 3) (zero for a degenerate face)."""
    normals = face_normals(positions[mesh.faces])
    return normals / np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-300)


#: A cap face counts as keeping its orientation in ``cap_is_embedded`` when its projected area is above this fraction
#: of its area (a face seen nearly edge-on is left to the exact test).
EDGE_ON = 1e-6


def cap_is_embedded(vertices: np.ndarray, mesh: _MeshTopology) -> bool:
    """Whether no two faces of the pole's cap (``mesh.cap_faces``, the faces with a vertex in the first ``FAN_RINGS``
    rings; ``vertices`` (V, 3); a mesh with a pole and more rings) can meet unless they share a vertex, so
    ``crossing_faces`` would find none there.

    Projected along the cap's area-weighted mean normal, every face must keep a positive area (above ``EDGE_ON`` of
    its own) and the border ring must turn about the projected pole in steps of one sign, each less than pi, once
    around: a star-shaped, hence simple, polygon. A piecewise-linear map of a disc that keeps the orientation of
    every face and is one-to-one on the border is one-to-one (the number of preimages of a point is the border's
    winding number about it), so distinct points of the cap project to distinct points. False when either test
    fails (the cap may still be clear: the exact test decides then)."""
    normals = face_normals(vertices[mesh.cap_faces])  # (F_cap, 3), twice the area
    axis = normals.sum(axis=0)
    length = np.linalg.norm(axis)
    if not length > 0:
        return False
    axis /= length
    if not np.all(normals @ axis > EDGE_ON * np.linalg.norm(normals, axis=1)):
        return False
    first = np.cross(axis, np.eye(3)[np.argmin(np.abs(axis))])
    first /= np.linalg.norm(first)
    second = np.cross(axis, first)
    border = vertices[mesh.cap_border] - vertices[0]
    angles = np.arctan2(border @ second, border @ first)
    steps = np.angle(np.exp(1j * (np.roll(angles, -1) - angles)))  # (n_v,) in (-pi, pi]
    one_sign = np.all(steps > 0) or np.all(steps < 0)
    return bool(one_sign and np.all(np.abs(steps) < np.pi) and abs(abs(steps.sum()) - 2 * np.pi) < 1e-6)


def _dihedral_cos(normals: np.ndarray, mesh: _MeshTopology) -> np.ndarray:
    """(E,) cosine between the unit ``normals`` (F, 3) of the two faces of every interior edge (``mesh.face_pairs``)."""
    a, b = mesh.face_pairs.T
    return np.einsum("ij,ij->i", normals[a], normals[b])


def _edge_faces(edges: np.ndarray, mesh: _MeshTopology) -> np.ndarray:
    """(F,) bool: the faces on the interior edges selected by ``edges`` (E,) bool."""
    mask = np.zeros(len(mesh.faces), dtype=bool)
    mask[mesh.face_pairs[edges].ravel()] = True
    return mask


def _crossings(vertices: np.ndarray, primitive: np.ndarray, mesh: _MeshTopology,
               also: np.ndarray | None = None) -> np.ndarray:
    """(F,) bool: the faces found crossing another near a suspect (or near the vertices ``also``, (V,) bool).

    Suspects, searched ``SEARCH_RINGS`` around: faces turned against the primitive, edges creased against it
    (``CREASE_COS``, ``CREASE_GAIN``); the pole's first ``FAN_RINGS`` rings; and, searched ``HORN_RINGS`` around, edges
    already sharp on the primitive (the RV's horns: two sheets meeting at a knife edge, which the flow can push through
    each other without turning or creasing a face)."""
    normals, normals0 = _unit_normals(vertices, mesh), _unit_normals(primitive, mesh)
    cos, cos0 = _dihedral_cos(normals, mesh), _dihedral_cos(normals0, mesh)
    creased = (cos < CREASE_COS) & (cos < cos0 - CREASE_GAIN)
    turned = np.einsum("ij,ij->i", normals, normals0) < 0  # against the same face's normal on the primitive
    suspect = turned | _edge_faces(creased, mesh)
    seeds = mesh.vertices_of(suspect)
    if also is not None:
        seeds |= also
    horns = mesh.vertices_of(_edge_faces(cos0 < CREASE_COS, mesh))
    near = mesh.grow(seeds, SEARCH_RINGS) | mesh.grow(horns, HORN_RINGS)
    crossing = np.zeros(len(mesh.faces), dtype=bool)
    if mesh.cap_border is not None and not near[~mesh.cap].any() and cap_is_embedded(vertices, mesh):
        return crossing  # nothing to search but the cap, and the cap cannot cross itself
    near |= mesh.cap
    if near.any():
        region = mesh.faces_within(near)
        crossing[region] = crossing_faces(vertices, mesh.faces[region])
    return crossing


def refilled(vertices: np.ndarray, primitive: np.ndarray, mesh: _MeshTopology, patch: np.ndarray,
             taper: np.ndarray | float = 1.0) -> np.ndarray:
    """``vertices`` (V, 3) with the patch (``(V,)`` bool) refilled from its border: the least-squares affine map of
    the primitive fitted over the patch and ``BORDER_RINGS`` rings around it (a cap's border alone is a nearly flat
    annulus, which leaves the map's axial part undetermined), plus the harmonic interpolation
    (``_MeshTopology.laplacian`` on the primitive) of what the affine map leaves on the border. Continuous at the
    border, exact where the flow is affine there; an affine map cannot fold the primitive, and the harmonic part is
    the smoothest that meets the rest of the surface."""
    fitted = mesh.grow(patch, BORDER_RINGS)
    design = np.c_[primitive, np.ones(len(primitive))]
    affine = np.linalg.lstsq(design[fitted], vertices[fitted], rcond=None)[0]  # (4, 3)
    mapped = design @ affine
    inside, outside = np.flatnonzero(patch), np.flatnonzero(~patch)
    out = vertices.copy()
    out[inside] = mapped[inside]
    if np.any(taper):
        laplacian = mesh.laplacian(primitive)[inside]
        rhs = -laplacian[:, outside] @ (vertices - mapped)[outside]
        harmonic = spsolve(laplacian[:, inside].tocsc(), rhs).reshape(len(inside), 3)
        out[inside] += np.broadcast_to(taper, patch.shape)[inside, None] * harmonic
    return out


def _patches(mesh: _MeshTopology, crossing: np.ndarray):
    """``(patch, taper)`` pairs to refill, widening: apex caps when crossings lie within ``MAX_CAP_RINGS`` of a pole,
    else rings grown around the crossing faces. Each patch is tried with the harmonic part off (the affine map alone:
    it cannot fold inside, but may leave a step at the border) and on; on a cap it is tapered from 0 at the pole to 1
    at the border, as the cap's slivers near the pole fold at any bend of it."""
    apex = crossing & (mesh.face_ring <= MAX_CAP_RINGS) if mesh.n_v else np.zeros_like(crossing)
    if apex.any():
        outermost = int(mesh.face_ring[apex].max())
        for widening in WIDENINGS:
            rings = outermost + MARGIN_RINGS + widening
            cap = mesh.vertex_ring <= rings
            yield cap, 0.0
            yield cap, mesh.vertex_ring / (rings + 1.0)
        return
    core = mesh.vertices_of(crossing)
    for rings in PATCH_RINGS:
        patch = mesh.grow(core, rings)
        yield patch, 0.0
        yield patch, 1.0


def _repair_once(vertices: np.ndarray, primitive: np.ndarray, mesh: _MeshTopology,
                 crossing: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """The first refill of ``_patches`` that leaves its own patch clear (else the one that leaves fewest crossings),
    with the crossings left; None when none leaves fewer than ``crossing``."""
    best = None
    for patch, taper in _patches(mesh, crossing):
        if patch.all():
            break
        candidate = refilled(vertices, primitive, mesh, patch, taper)
        grown = mesh.grow(patch, BORDER_RINGS)
        left = _crossings(candidate, primitive, mesh, also=grown)
        if not (left & mesh.faces_within(grown)).any():
            return candidate, left
        if left.sum() < crossing.sum() and (best is None or left.sum() < best[1].sum()):
            best = candidate, left
    return best


def _unfolded(vertices: np.ndarray, primitive: np.ndarray, mesh: _MeshTopology, surface: str,
              report: bool = True) -> np.ndarray | None:
    """Vertices (V, 3) with the folds repaired, an apex cap first and then each other fold (``MAX_REPAIRS`` refills at
    most); None when the surface is clear (or no repair helps). ``report``: warn of the folds left."""
    crossing = _crossings(vertices, primitive, mesh)
    found = int(crossing.sum())
    if not found:
        return None
    current = vertices
    for _ in range(MAX_REPAIRS):
        step = _repair_once(current, primitive, mesh, crossing)
        if step is None:
            break
        current, crossing = step
        if not crossing.any():
            return current
    warn = log.warning if report else log.debug
    if current is vertices:
        warn("%s: %d face(s) cross and no repair reduces them", surface, found)
        return None
    warn("%s: %d of %d crossing face(s) are left after the repair", surface, int(crossing.sum()), found)
    return current
