"""Folds of the apex cap after the flow: found, and replaced by the flow's best affine map there.

Each surface's apex is one vertex fanned to its first ring, which at the default 50 x 100 grid lies about 1 mm from
it and 0.03 mm above it, and the rings after it are as close: a nearly flat cap of slivers. A flow that pulls the cap
toward nearby contours can move a vertex across its neighbours there (the continuous map stays a diffeomorphism; the
chords between its samples need not), and the cap folds. ``unfold_pole_fans`` finds faces whose normal turned against
the primitive's (a fold turns at least one), and where they lie within ``MAX_CAP_RINGS`` of the apex it moves the
cap up to them (and ``MARGIN_RINGS`` beyond) onto the least-squares affine map of its primitive positions, fitted over
the cap and ``MARGIN_RINGS`` more: an affine map cannot fold the primitive's cap. A fan can also fold without turning a
face, so the faces of the pole's first ``FAN_RINGS`` rings are always tested for crossings (``crossing_faces``). The
repaired cap is tested so too and widened until it is clear. Vertex correspondence is kept; a surface without a
turned face or a crossing fan is returned unchanged.
"""

from __future__ import annotations

import logging
from dataclasses import replace

import numpy as np
import torch

from ndm.geometry.intersection import crossing_faces
from ndm.geometry.sampling import face_normals
from ndm.model.ndm import NDMOutput
from ndm.model.topology import grid_uv, poles

log = logging.getLogger(__name__)

#: Rings beyond the outermost turned face that the repaired cap covers, and beyond the cap that the affine map is
#: fitted over and the crossings are tested on.
MARGIN_RINGS = 2
#: Widenings of the cap (in rings) tried after the first, when the repaired cap still crosses.
WIDENINGS = (0, 3, 6)
#: A fold farther from the apex than this many rings is not a cap fold: it is reported, not repaired.
MAX_CAP_RINGS = 16
#: Rings after the pole whose faces are always tested for crossings: a fan can fold without turning a face.
FAN_RINGS = 5


def unfold_pole_fans(output: NDMOutput) -> NDMOutput:
    """``output`` with every folded apex cap of every subject repaired (no gradient)."""
    surfaces = dict(output.surfaces)
    for name, surface in output.surfaces.items():
        n_u, n_v = surface.resolution
        if not poles(grid_uv(name, n_u, n_v, surface.u_range)[0])[0]:
            continue
        faces = surface.faces.cpu().numpy()
        repaired = [_unfolded(v.detach().cpu().numpy().astype(np.float64), p.detach().cpu().numpy(), faces, n_v, name)
                    for v, p in zip(surface.vertices, surface.global_vertices)]
        if any(r is not None for r in repaired):
            vertices = torch.stack([v if r is None else torch.as_tensor(r, dtype=v.dtype, device=v.device)
                                    for v, r in zip(surface.vertices.detach(), repaired)])
            surfaces[name] = replace(surface, vertices=vertices)
    return replace(output, surfaces=surfaces)


def _cap_crosses(vertices: np.ndarray, faces: np.ndarray, rings: int, n_v: int) -> bool:
    """Whether the faces of the pole and its first ``rings`` rings cross each other."""
    end = 1 + rings * n_v
    return bool(crossing_faces(vertices[:end], faces[(faces < end).all(1)]).any())


def turned_faces(vertices: np.ndarray, primitive: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(F,) bool: the faces whose normal points against the same face's normal on the primitive."""
    turned = face_normals(vertices[faces]), face_normals(primitive.astype(np.float64)[faces])
    return np.einsum("ij,ij->i", *turned) < 0


def _unfolded(vertices: np.ndarray, primitive: np.ndarray, faces: np.ndarray, n_v: int,
              surface: str) -> np.ndarray | None:
    """Vertices (V, 3) with the apex cap (vertex 0 and the rings after it, ``n_v`` vertices each) repaired where a
    face turned; None when none did."""
    turned = turned_faces(vertices, primitive, faces)
    fan = _cap_crosses(vertices, faces, FAN_RINGS, n_v)
    if not turned.any() and not fan:
        return None
    outermost = int(faces[turned].max() - 1) // n_v + 1 if turned.any() else 0  # ring of a turned face's farthest vertex
    outermost = max(outermost, FAN_RINGS - MARGIN_RINGS if fan else 0)
    if outermost > MAX_CAP_RINGS:
        log.debug("%s: %d face(s) turned %d rings from the apex (a bend, or a fold no cap repair reaches)", surface,
                  int(turned.sum()), outermost)
        return None
    for widening in WIDENINGS:
        rings = outermost + MARGIN_RINGS + widening
        cap, end = 1 + rings * n_v, 1 + (rings + MARGIN_RINGS) * n_v
        design = np.c_[primitive[:end], np.ones(end)]
        affine = np.linalg.lstsq(design, vertices[:end], rcond=None)[0]  # (4, 3)
        vertices[:cap] = design[:cap] @ affine
        if not _cap_crosses(vertices, faces, rings + MARGIN_RINGS, n_v):
            return vertices
    log.warning("%s: the apex cap still self-intersects after repairing %d rings", surface, rings)
    return vertices
