"""The mean of several forward passes of one subject: test-time averaging over the encoder's input resampling.

The encoder reads a fixed number of points (``EncoderConfig.n_points``, 512 for the shipped model), drawn from the
cloud with a seed; a clinical cloud has 1,000-3,000 contour points, so each draw sees another subset and the
prediction varies with it (on the robustness study's ``clinical`` level by about 0.1 mm of CD). Every pass decodes
the same (u, v) grid, so vertex k is the same anatomical point in every pass and the passes can be averaged vertex
by vertex; the parameter functions are averaged alike, the pose's unit quaternion after aligning the signs
(q and -q are one rotation). The mean of fold-free meshes need not be fold-free: the caller's fold guard
(``ndm.model.fold_guard``) checks it.
"""

from __future__ import annotations

from dataclasses import fields, replace

import torch

from ndm.model.ndm import NDMOutput, SurfaceOutput
from ndm.model.primitive import PrimitiveParams


def mean_output(output: NDMOutput) -> NDMOutput:
    """``output`` of B passes of one subject -> one subject (B = 1): vertices, primitive vertices, parameters and
    code averaged over the batch."""
    z = None if output.z is None else output.z.mean(0, keepdim=True)
    return replace(output, surfaces={s: _mean_surface(out) for s, out in output.surfaces.items()}, z=z)


def _mean_surface(surface: SurfaceOutput) -> SurfaceOutput:
    return replace(surface, vertices=surface.vertices.mean(0, keepdim=True),
                   global_vertices=surface.global_vertices.mean(0, keepdim=True), params=mean_params(surface.params))


def mean_params(params: PrimitiveParams) -> PrimitiveParams:
    """(B, ...) parameters -> (1, ...): each field's batch mean; the quaternion's sign-aligned, normalised mean;
    knots shared by the batch kept (one row per sample: the first row, which the batch of one cloud shares)."""
    values = {}
    for field in fields(PrimitiveParams):
        value = getattr(params, field.name)
        if value is None or (field.name == "u_knots" and value.dim() == 1):
            values[field.name] = value
        elif field.name == "u_knots":
            values[field.name] = value[:1]
        elif field.name == "quaternion":
            signs = torch.where((value * value[:1]).sum(-1, keepdim=True) < 0, -1.0, 1.0).to(value.dtype)
            mean = (signs * value).mean(0, keepdim=True)
            values[field.name] = mean / mean.norm(dim=-1, keepdim=True)
        else:
            values[field.name] = value.mean(0, keepdim=True)
    return PrimitiveParams(**values)
