"""Folded pole fans after the flow: found, and replaced by the flow's best affine map there.

Each surface's apex is one vertex fanned to its first ring, which at the default 50 x 100 grid lies about 1 mm from
it and 0.03 mm above it: a nearly flat cap of slivers. A flow that pulls the cap toward nearby contours can move the
pole outside the image of its ring (the continuous map stays a diffeomorphism; the chords between its samples need
not), and the fan folds. ``unfold_pole_fans`` tests the faces of the first rings for crossings and, where they
cross, moves the cap's rings to the least-squares affine map of their primitive positions (fitted over the cap and
``MARGIN_RINGS`` more), which cannot fold the primitive's fan, widening the cap (``CAP_RINGS``) until its
neighbourhood is clear. Vertex correspondence is kept; a surface whose fan is clear is returned unchanged.
"""

from __future__ import annotations

import logging
from dataclasses import replace

import numpy as np
import torch

from ndm.geometry.intersection import crossing_faces
from ndm.model.ndm import NDMOutput
from ndm.model.topology import grid_uv, poles

log = logging.getLogger(__name__)

#: Rings of the cap repaired at each attempt, in order.
CAP_RINGS = (3, 6, 10)
#: Rings beyond the cap that are tested with it, and that the affine map is fitted over.
MARGIN_RINGS = 2


def unfold_pole_fans(output: NDMOutput) -> NDMOutput:
    """``output`` with every folded apex fan of every subject repaired (no gradient)."""
    surfaces = dict(output.surfaces)
    for name, surface in output.surfaces.items():
        n_u, n_v = surface.resolution
        if not poles(grid_uv(name, n_u, n_v, surface.u_range)[0])[0]:
            continue
        faces = surface.faces.cpu().numpy()
        repaired = [_unfolded(v.detach().cpu().numpy().astype(np.float64), p.detach().cpu().numpy(), faces, n_v)
                    for v, p in zip(surface.vertices, surface.global_vertices)]
        if any(r is not None for r in repaired):
            vertices = torch.stack([v if r is None else torch.as_tensor(r, dtype=v.dtype, device=v.device)
                                    for v, r in zip(surface.vertices.detach(), repaired)])
            surfaces[name] = replace(surface, vertices=vertices)
    return replace(output, surfaces=surfaces)


def _unfolded(vertices: np.ndarray, primitive: np.ndarray, faces: np.ndarray, n_v: int) -> np.ndarray | None:
    """Vertices (V, 3) with the apex cap (vertex 0 and the rings after it, ``n_v`` vertices each) repaired where its
    faces cross; None when they do not."""
    changed = False
    for rings in CAP_RINGS:
        end = 1 + (rings + MARGIN_RINGS) * n_v
        near = faces[(faces < end).all(1)]
        if not crossing_faces(vertices[:end], near).any():
            return vertices if changed else None
        design = np.c_[primitive[:end], np.ones(end)]
        affine = np.linalg.lstsq(design, vertices[:end], rcond=None)[0]  # (4, 3)
        cap = 1 + rings * n_v
        vertices[:cap] = design[:cap] @ affine
        changed = True
    end = 1 + (CAP_RINGS[-1] + MARGIN_RINGS) * n_v
    if crossing_faces(vertices[:end], faces[(faces < end).all(1)]).any():
        log.warning("an apex fan still self-intersects after repairing %d rings", CAP_RINGS[-1])
    return vertices
