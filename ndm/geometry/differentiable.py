"""Point-to-surface distances in torch, differentiable in the mesh's vertices (and the points).

``ndm.geometry.distance.point_to_mesh_mm`` measures (VTK, NumPy, no gradient); this module is what an optimiser
minimises. The closest point on a triangle follows Ericson, *Real-Time Collision Detection* (2005), 5.1.5: the
Voronoi region of the query (a vertex, an edge or the face) decides the barycentric coordinates, which are then
smooth functions of the inputs inside each region.
"""

from __future__ import annotations

import torch


def closest_points_on_triangles(p: torch.Tensor, a: torch.Tensor, b: torch.Tensor, c: torch.Tensor) -> torch.Tensor:
    """The closest point to ``p`` on each triangle (a, b, c); all (..., 3), broadcast together."""
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = (ab * ap).sum(-1), (ac * ap).sum(-1)
    bp = p - b
    d3, d4 = (ab * bp).sum(-1), (ac * bp).sum(-1)
    cp = p - c
    d5, d6 = (ab * cp).sum(-1), (ac * cp).sum(-1)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    tiny = torch.finfo(p.dtype).tiny

    def ratio(num: torch.Tensor, den: torch.Tensor) -> torch.Tensor:
        return num / torch.where(den.abs() > tiny, den, torch.full_like(den, tiny))

    # inside the face: barycentric (1 - v - w, v, w)
    total = va + vb + vc
    v_face, w_face = ratio(vb, total), ratio(vc, total)
    result = a + v_face[..., None] * ab + w_face[..., None] * ac
    # edges (checked before the vertices, which override them)
    on_bc = (va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0)
    t_bc = ratio(d4 - d3, (d4 - d3) + (d5 - d6))
    result = torch.where(on_bc[..., None], b + t_bc[..., None] * (c - b), result)
    on_ac = (vb <= 0) & (d2 >= 0) & (d6 <= 0)
    t_ac = ratio(d2, d2 - d6)
    result = torch.where(on_ac[..., None], a + t_ac[..., None] * ac, result)
    on_ab = (vc <= 0) & (d1 >= 0) & (d3 <= 0)
    t_ab = ratio(d1, d1 - d3)
    result = torch.where(on_ab[..., None], a + t_ab[..., None] * ab, result)
    # vertices
    result = torch.where(((d6 >= 0) & (d5 <= d6))[..., None], c, result)
    result = torch.where(((d3 >= 0) & (d4 <= d3))[..., None], b, result)
    result = torch.where(((d1 <= 0) & (d2 <= 0))[..., None], a, result)
    return result


def nearest_faces(points: torch.Tensor, vertices: torch.Tensor, faces: torch.Tensor, k: int = 8) -> torch.Tensor:
    """(M, k) long: for each point (M, 3), the ``k`` faces of the mesh whose centroids are nearest (no gradient).

    The candidates :func:`point_to_mesh` searches; an optimiser that moves the mesh a little per step can keep
    them for several steps.
    """
    with torch.no_grad():
        centroids = vertices[faces].mean(1)
        return torch.cdist(points, centroids).topk(min(k, len(faces)), largest=False).indices


def point_to_mesh(points: torch.Tensor, vertices: torch.Tensor, faces: torch.Tensor,
                  candidates: torch.Tensor | None = None) -> torch.Tensor:
    """Distance of every point (M, 3) to the triangle mesh (vertices (V, 3), faces (F, 3) long): (M,).

    The closest triangle is searched among ``candidates`` (M, k) face indices, by default :func:`nearest_faces`
    (exact where the closest triangle's centroid is among the 8 nearest, as on the model's grids away from
    sliver triangles; tested against VTK). Gradients flow to ``points`` and ``vertices``.

    The closest of the k candidates is chosen without gradient and only its distance is recomputed with one: the
    value and gradient of the minimum over all k (ties aside), with a k-th of the backward pass.
    """
    if candidates is None:
        candidates = nearest_faces(points, vertices, faces)
    with torch.no_grad():
        tri = faces[candidates]  # (M, k, 3)
        closest = closest_points_on_triangles(points[:, None], *vertices[tri].unbind(2))
        best = (closest - points[:, None]).norm(dim=-1).argmin(1)
        tri = tri[torch.arange(len(tri), device=tri.device), best]  # (M, 3): each point's closest triangle
    closest = closest_points_on_triangles(points, *vertices[tri].unbind(1))
    return (closest - points).norm(dim=-1)
