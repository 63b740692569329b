"""Training losses of the NDM (normalised units). Per-subject functions return (B,); ``ndm_loss``
averages over the batch."""

from __future__ import annotations

from collections.abc import Iterator, Mapping

import torch

from ndm.anatomy import SURFACES
from ndm.model.primitive import PrimitiveParams
from ndm.model.stages import enabled
from ndm.model.topology import grid_edges

DEFAULT_WEIGHTS: dict[str, float] = {"chamfer": 1.0, "displacement": 0.1, "smoothness": 0.05, "roughness": 0.0,
                                     "normal": 0.0}
#: The parameter functions of u that ``roughness_loss`` penalises (a1_septal only where the surface has one).
ROUGH_FUNCTIONS = ("a1", "a2", "a3", "a1_septal", "exo", "eyo")
_CHUNK = 4096


def _face_area_vectors(vertices: torch.Tensor, faces: torch.Tensor) -> torch.Tensor:
    """(B, F, 3) each face's normal times twice its area, vertices (B, V, 3), faces (F, 3) long."""
    tri = vertices[:, faces]  # (B, F, 3, 3)
    return torch.linalg.cross(tri[:, :, 1] - tri[:, :, 0], tri[:, :, 2] - tri[:, :, 0])


def _to_vertices(per_face: torch.Tensor, faces: torch.Tensor, n_vertices: int) -> torch.Tensor:
    """(B, V, ...) the sum over the faces around each vertex of ``per_face`` (B, F, ...)."""
    out = per_face.new_zeros((per_face.shape[0], n_vertices, *per_face.shape[2:]))
    corners = per_face[:, :, None].expand(-1, -1, 3, *per_face.shape[2:])
    return out.index_add_(1, faces.reshape(-1), corners.reshape(per_face.shape[0], -1, *per_face.shape[2:]))


def vertex_area_weights(vertices: torch.Tensor, faces: torch.Tensor) -> torch.Tensor:
    """(B, V) share of each vertex in its mesh's area: a third of the area of every face around it, divided by
    the mesh's total area (each row sums to 1). vertices (B, V, 3), faces (F, 3) long. Detached: a weight,
    not a term the optimiser could lower by shrinking triangles."""
    area = 0.5 * _face_area_vectors(vertices.detach(), faces).norm(dim=-1)
    weights = _to_vertices(area / 3, faces, vertices.shape[1])
    return weights / weights.sum(1, keepdim=True).clamp_min(torch.finfo(vertices.dtype).tiny)


def vertex_normals(vertices: torch.Tensor, faces: torch.Tensor) -> torch.Tensor:
    """(B, V, 3) unit normals (differentiable): the area-weighted sum of the normals of the faces around each
    vertex, normalised. vertices (B, V, 3), faces (F, 3) long; oriented as the faces' winding."""
    summed = _to_vertices(_face_area_vectors(vertices, faces), faces, vertices.shape[1])
    return summed / summed.norm(dim=-1, keepdim=True).clamp_min(torch.finfo(vertices.dtype).eps)


def _squared_distance_chunks(a: torch.Tensor, b: torch.Tensor) -> Iterator[tuple[int, torch.Tensor]]:
    """``(start, d2)`` over chunks of ``_CHUNK`` of a's points: d2 (B, chunk, Q) the squared distances from
    a[:, start:start + chunk] (of a (B, P, 3)) to b (B, Q, 3), as |a|^2 + |b|^2 - 2 a.b (may round below 0)."""
    b2 = b.square().sum(-1)[:, None, :]
    for start in range(0, a.shape[1], _CHUNK):
        a_chunk = a[:, start:start + _CHUNK]
        yield start, a_chunk.square().sum(-1)[:, :, None] + b2 - 2 * a_chunk @ b.transpose(1, 2)


def chamfer_distance(
    a: torch.Tensor, b: torch.Tensor, b_mask: torch.Tensor | None = None, squared: bool = True,
    a_weights: torch.Tensor | None = None,
) -> torch.Tensor:
    """Symmetric Chamfer distance (B,) between a (B, P, 3) and b (B, Q, 3):
    0.5 * (sum_i w_i min_j d(a_i, b_j) + mean_j min_i d(a_i, b_j)), with d the squared Euclidean distance
    (``squared=True``, default, the training loss) or the Euclidean distance (``squared=False``), and
    w = ``a_weights`` (B, P) summing to 1 per subject (default: 1 / P, the plain mean).
    ``b_mask`` (B, Q) bool marks the valid points of b (padding excluded from both directions).
    Computed in chunks of a's points to bound memory."""
    if b_mask is None:
        b_mask = torch.ones(b.shape[:2], dtype=torch.bool, device=b.device)
    if not bool(b_mask.any(1).all()):
        raise ValueError("chamfer_distance: a subject has no valid target point (b_mask all false)")
    far = torch.finfo(a.dtype).max
    a_to_b, b_to_a = [], None
    for _, d2 in _squared_distance_chunks(a, b):
        d2 = d2.clamp_min(0)
        a_to_b.append(d2.masked_fill(~b_mask[:, None, :], far).amin(2))
        col = d2.amin(1)
        b_to_a = col if b_to_a is None else torch.minimum(b_to_a, col)
    ab, ba = torch.cat(a_to_b, 1), b_to_a
    if not squared:
        ab, ba = ab.clamp_min(1e-12).sqrt(), ba.clamp_min(1e-12).sqrt()
    mask = b_mask.to(a.dtype)
    a_term = ab.mean(1) if a_weights is None else (ab * a_weights).sum(1)
    return 0.5 * (a_term + (ba * mask).sum(1) / mask.sum(1))


def _nearest(a: torch.Tensor, b: torch.Tensor, b_mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Nearest-neighbour indices (no gradient): a (B, P, 3) -> b (B, Q, 3) as (B, P) over b's valid points, and
    b -> a as (B, Q). Chunked over a's points as ``chamfer_distance``."""
    with torch.no_grad():
        far = torch.finfo(a.dtype).max
        a_to_b, best, b_to_a = [], None, None
        for start, d2 in _squared_distance_chunks(a, b):
            a_to_b.append(d2.masked_fill(~b_mask[:, None, :], far).argmin(2))
            value, index = d2.min(1)
            if best is None:
                best, b_to_a = value, index
            else:
                closer = value < best
                best, b_to_a = torch.where(closer, value, best), torch.where(closer, index + start, b_to_a)
        return torch.cat(a_to_b, 1), b_to_a


def normal_loss(
    vertices: torch.Tensor, faces: torch.Tensor, targets: torch.Tensor, target_normals: torch.Tensor,
    target_mask: torch.Tensor | None = None,
) -> torch.Tensor:
    """L_n (B,): one minus the normal consistency of ``ndm.evaluate.metrics.normal_consistency``, made
    differentiable: 1 - 0.5 * (sum_i w_i |n_i . m_nn(i)| + mean_j |m_j . n_nn(j)|), with n the mesh's
    ``vertex_normals`` at vertices (B, V, 3) (faces (F, 3)), m the unit ``target_normals`` (B, Q, 3) of
    ``targets`` (B, Q, 3), nn the nearest neighbour (not differentiated) and w the ``vertex_area_weights``.
    0 when every normal agrees with its neighbour's up to sign; ``target_mask`` (B, Q) bool as in
    ``chamfer_distance``."""
    if target_mask is None:
        target_mask = torch.ones(targets.shape[:2], dtype=torch.bool, device=targets.device)
    normals = vertex_normals(vertices, faces)
    to_target, to_vertex = _nearest(vertices, targets, target_mask)
    cos_v = (normals * target_normals.gather(1, to_target[..., None].expand(-1, -1, 3))).sum(-1).abs()
    cos_t = (target_normals * normals.gather(1, to_vertex[..., None].expand(-1, -1, 3))).sum(-1).abs()
    mask = target_mask.to(vertices.dtype)
    consistency = 0.5 * ((cos_v * vertex_area_weights(vertices, faces)).sum(1) + (cos_t * mask).sum(1) / mask.sum(1))
    return 1 - consistency


def displacement_loss(final: torch.Tensor, global_vertices: torch.Tensor) -> torch.Tensor:
    """L_d (B,): mean over vertices of ||Q' - s_g||^2, final and global (B, V, 3)."""
    return (final - global_vertices).square().sum(-1).mean(1)


def smoothness_loss(
    displacement: torch.Tensor, surface: str, n_u: int, n_v: int, u_range: tuple[float, float] | None = None
) -> torch.Tensor:
    """L_s (B,): mean over the grid's u- and v-neighbour pairs (k, l) of ||D_k - D_l||^2, D (B, V, 3)
    the flow displacement in the vertex order of (surface, n_u, n_v)."""
    edges = grid_edges(surface, n_u, n_v, u_range).to(displacement.device)
    return (displacement[:, edges[:, 0]] - displacement[:, edges[:, 1]]).square().sum(-1).mean(1)


def roughness_loss(params: PrimitiveParams) -> torch.Tensor:
    """L_r (B,): the parameter functions' curvature along u, summed over ``ROUGH_FUNCTIONS``: the mean over the
    inner knots of f''(t)^2, with t = (u - u_0) / (u_U-1 - u_0) in [0, 1] and f'' the second difference of the
    U knot values times (U - 1)^2 (so the value does not depend on U). params: functions (B, U), U >= 3.
    A straight-line function costs 0; cos(k pi t) of amplitude A costs about A^2 (k pi)^4 / 2."""
    n_knots = params.u_knots.shape[0]
    if n_knots < 3:
        return params.a1.new_zeros(params.a1.shape[0])
    present = [f for f in (getattr(params, name) for name in ROUGH_FUNCTIONS) if f is not None]
    f = torch.stack(present, 1)  # (B, F, U): every function's second differences at once
    second = (f[..., 2:] - 2 * f[..., 1:-1] + f[..., :-2]) * (n_knots - 1) ** 2
    return second.square().mean(2).sum(1)


def ndm_loss(
    output,
    targets: Mapping[str, torch.Tensor],
    weights: Mapping[str, float] | None = None,
    stage: str | None = None,
    target_masks: Mapping[str, torch.Tensor] | None = None,
    target_normals: Mapping[str, torch.Tensor] | None = None,
) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """Total loss (scalar) and its parts for an ``NDMOutput``.

    targets: surface -> (B, M, 3) points (normalised); target_masks: optional surface -> (B, M) bool;
    target_normals: surface -> (B, M, 3) unit normals of the targets, needed when the ``normal`` weight is not 0.
    Chamfer (squared) is summed over the surfaces; displacement and smoothness (of the flow's
    displacement, summed over surfaces) only count when the flow is enabled at ``stage``
    (default: the output's stage); the normal term (``normal_loss``, summed over surfaces) counts at every stage
    and is computed only when its weight is not 0; roughness (``roughness_loss`` of the parameter functions, summed over
    surfaces) counts at every stage and is computed only when its weight is not 0. Parts: "chamfer_<surface>",
    "chamfer", "displacement", "smoothness", "roughness", "normal", "total" (batch means; detached)."""
    w = {**DEFAULT_WEIGHTS, **(weights or {})}
    if w["normal"] and not target_normals:
        raise ValueError("ndm_loss: the normal weight is not 0 but no target normals were given")
    stage = stage or output.stage
    parts: dict[str, torch.Tensor] = {}
    chamfer = disp = smooth = rough = normal = 0.0
    for s in SURFACES:
        out = output[s]
        mask = None if target_masks is None else target_masks.get(s)
        cd = chamfer_distance(out.vertices, targets[s], mask).mean()
        parts[f"chamfer_{s}"] = cd.detach()
        chamfer = chamfer + cd
        if enabled("flow", stage):
            d = out.vertices - out.global_vertices
            disp = disp + displacement_loss(out.vertices, out.global_vertices).mean()
            smooth = smooth + smoothness_loss(d, s, *out.resolution, out.u_range).mean()
        if w["roughness"]:
            rough = rough + roughness_loss(out.params).mean()
        if w["normal"]:
            normal = normal + normal_loss(out.vertices, out.faces, targets[s], target_normals[s], mask).mean()
    total = (w["chamfer"] * chamfer + w["displacement"] * disp + w["smoothness"] * smooth + w["roughness"] * rough
             + w["normal"] * normal)
    parts_in_order = (("chamfer", chamfer), ("displacement", disp), ("smoothness", smooth), ("roughness", rough),
                      ("normal", normal), ("total", total))
    for name, value in parts_in_order:
        parts[name] = torch.as_tensor(value).detach()
    return total, parts
