"""Deformable superquadric primitives with parameter functions of u (pure tensor geometry).

Local shape (normalised units) at grid node (u, v):

    s(u, v) = a0 * (a1(u) cos u cos v, a2(u) cos u sin v, a3(u) sin u) + (exo(u), eyo(u), 0)

and the vertex is ``q = centre + R(quaternion) s``. The RV is a blend of two halves glued along the seam
cos v = 0: the free-wall half (cos v >= 0) is the half-ellipse above, the septal half (cos v < 0) has the x term
a0 a1_septal(u) cos u cos v |cos v|^(p - 1), p the septal power (``septal_power``, ``NDMConfig.rv_septal_power``).
The x term is zero on the seam, so the surface is continuous there for any scales (a crease, not a gap). The heads
keep ``-a1 < a1_septal < 0``: the septal half is mirrored to +x, inside the free wall, so the RV is a crescent
whose septum bulges toward the free wall (the LV pushing into the RV cavity) and the halves never cross. With p = 1
the septum is a half-ellipse that meets the free wall tangentially: the crescent's tips (the horns, the RV's septal
insertions) are cusps whose two sheets are a fraction of a millimetre apart over several grid columns. With p = 2
the septum leaves each horn at a finite angle (slope dx/dy = 2 |a1_septal| / a2 against the free wall's vertical
tangent), as the RV's insertions do, and the sheets part linearly from the tip.

RV local axes (documented convention): local +x points from the septum to the free wall, local +z is
the RV long axis (base at +z), local y = z cross x. Its canonical quaternion (config prior) is +90
degrees about z, which maps local +x to the normalised +y (the LV->RV direction): the septal half
faces the LV (-y). LV surfaces use the identity as canonical orientation (long axis = +z).

Parameter functions are given at U knots evenly spaced over the surface's u range and linearly
interpolated to any requested u, so a surface can be sampled at any (n_u, n_v).

No self-intersection by construction. Every row (fixed u) lies in the local plane z = h(u), the row height
h(u) = a0 a3(u) sin u. (1) The heads pass a3 through ``monotone_height``, which keeps h strictly increasing
in u on the whole u range (at every u, not only at the knots), so two different rows never share a plane:
triangles of non-adjacent row strips lie in disjoint slabs of z. (2) Within one row (one plane) the curve
is simple: an ellipse for the LV (a1, a2 > 0, cos u > 0 off the poles), a crescent for the RV whose septal
half stays strictly inside the free wall (0 < -a1_septal < a1, see ``SurfaceHeads.assemble``, and p >= 1, so that
|a1_septal| |cos v|^p < a1 |cos v| at every v off the seam). The exo/eyo
offsets, scale a0, rotation and centre do not change either property. The NODE flow is a diffeomorphism, so
the flowed surface inherits it (up to the discretisation of the ODE and of the mesh). Not covered: the
triangle strip between two sampled RV rows at the crescent's horns (cos v = 0) can cross itself when a2 changes
fast relative to a1 from one row to the next, most easily with p = 1, where the two sheets meet tangentially.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import torch

from ndm.model.topology import collapse


@dataclass
class PrimitiveParams:
    """Parameters of one surface for a batch of B subjects (normalised units).

    a0 (B,) global scale; a1, a2, a3 (B, U) aspect ratios (a1 = RV free wall); exo, eyo (B, U) axis
    offsets; centre (B, 3); quaternion (B, 4) unit (w, x, y, z); u_knots (U,) radians (or (B, U), one row of knots
    per sample, see ``concatenate``);
    a1_septal (B, U) for the RV only (None for LV surfaces), negative for the crescent (see module doc);
    septal_power (B,) the exponent p of the septal half's profile (None: 1, the half-ellipse).
    """

    a0: torch.Tensor
    a1: torch.Tensor
    a2: torch.Tensor
    a3: torch.Tensor
    exo: torch.Tensor
    eyo: torch.Tensor
    centre: torch.Tensor
    quaternion: torch.Tensor
    u_knots: torch.Tensor
    a1_septal: torch.Tensor | None = None
    septal_power: torch.Tensor | None = None

    @classmethod
    def concatenate(cls, parts: list["PrimitiveParams"]) -> "PrimitiveParams":
        """The parts' batches as one (B = the sum), each sample with its own knots (``u_knots`` (B, U); the parts
        need as many knots). Where some parts have an RV septal scale, the others take ``a1_septal = a1`` and
        ``septal_power = 1``, which leaves their surface unchanged (the septal half then is the free wall's
        mirror image)."""
        septal = any(p.a1_septal is not None for p in parts)
        values = {f.name: torch.cat([getattr(p, f.name) for p in parts])
                  for f in fields(cls) if f.name not in ("u_knots", "a1_septal", "septal_power")}
        knots = torch.cat([p.u_knots.expand(p.a1.shape[0], -1) for p in parts])
        if not septal:
            return cls(**values, u_knots=knots)
        return cls(**values, u_knots=knots,
                   a1_septal=torch.cat([p.a1 if p.a1_septal is None else p.a1_septal for p in parts]),
                   septal_power=torch.cat([p.a0.new_ones(p.a0.shape) if p.a1_septal is None or p.septal_power is None
                                           else p.septal_power for p in parts]))

    def detach(self) -> "PrimitiveParams":
        """A copy with every tensor detached from the graph."""
        return replace(self, **{f.name: getattr(self, f.name).detach() for f in fields(self)
                                if getattr(self, f.name) is not None})


def quaternion_to_matrix(q: torch.Tensor) -> torch.Tensor:
    """(..., 4) quaternions (w, x, y, z), normalised here -> (..., 3, 3) rotation matrices."""
    w, x, y, z = (q / q.norm(dim=-1, keepdim=True)).unbind(-1)
    rows = [
        1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
        2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
        2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y),
    ]
    return torch.stack(rows, -1).reshape(q.shape[:-1] + (3, 3))


def quaternion_multiply(p: torch.Tensor, q: torch.Tensor) -> torch.Tensor:
    """Hamilton product p q of (..., 4) quaternions (w, x, y, z): rotation q first, then p."""
    pw, px, py, pz = p.unbind(-1)
    qw, qx, qy, qz = q.unbind(-1)
    return torch.stack([
        pw * qw - px * qx - py * qy - pz * qz,
        pw * qx + px * qw + py * qz - pz * qy,
        pw * qy - px * qz + py * qw + pz * qx,
        pw * qz + px * qy - py * qx + pz * qw,
    ], -1)


def interpolate_knots(values: torch.Tensor, knots: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
    """Linear interpolation of (..., U) values at evenly spaced ``knots`` (U,) to ``u`` (n,) -> (..., n); or, with
    one grid per sample, of (B, ..., U) values at knots (B, U) to u (B, n) -> (B, ..., n).
    u outside the knot range takes the end values."""
    n_knots = knots.shape[-1]
    if n_knots == 1:
        return values.expand(*values.shape[:-1], u.shape[-1])
    if knots.dim() == 2:  # per-sample grids: broadcast over the values' middle axes
        middle = [1] * (values.dim() - 2)
        knots, u = knots.reshape(knots.shape[0], *middle, n_knots), u.reshape(u.shape[0], *middle, u.shape[-1])
    s = ((u - knots[..., :1]) / (knots[..., -1:] - knots[..., :1]) * (n_knots - 1)).clamp(0, n_knots - 1)
    i0 = s.floor().long().clamp(max=n_knots - 2).expand(*values.shape[:-1], u.shape[-1])
    w = (s - i0).to(values.dtype)
    return values.gather(-1, i0) * (1 - w) + values.gather(-1, i0 + 1) * w


def height_increment_bounds(u_knots: torch.Tensor, margin: float = 0.9) -> tuple[torch.Tensor, torch.Tensor]:
    """Bounds (lower, upper), each (U-1,), on the knot-to-knot increment d_k = log a3_{k+1} - log a3_k that
    keep the row height h(u) = a3(u) sin u strictly increasing on [u_k, u_{k+1}] for the linearly
    interpolated a3 of ``interpolate_knots``; ``u_knots`` (U,) increasing radians in [-pi/2, pi/2].

    Proof: h'(u) = cos u (a3(u) + a3' tan u) with a3' = (a3_{k+1} - a3_k) / du constant on the interval;
    a3(u) + a3' tan u has derivative a3' (1 + sec^2 u), so its minimum is at u_k when a3 rises and at
    u_{k+1} when it falls. Rising: h' > 0 iff a3_{k+1} / a3_k < 1 + du cot|u_k| when u_k < 0 (always when
    u_k >= 0); falling: iff a3_k / a3_{k+1} < 1 + du cot u_{k+1} when u_{k+1} > 0 (always when u_{k+1} <= 0).
    So upper_k = margin * log(1 + du / |tan u_k|) (inf when u_k >= 0; 0 at the apex pole u_k = -pi/2: a3
    may not rise there) and lower_k = -margin * log(1 + du / tan u_{k+1}) (-inf when u_{k+1} <= 0);
    ``margin`` < 1 keeps the inequalities strict under rounding. At the poles cos u = 0 only at one point."""
    u = u_knots.detach().double()
    du = u[1:] - u[:-1]
    lo_u, hi_u = u[:-1], u[1:]
    inf = torch.full_like(du, math.inf)
    cot_lo = torch.cos(lo_u).clamp_min(0) / (-torch.sin(lo_u)).clamp_min(1e-300)  # cot|u_k| where u_k < 0
    cot_hi = torch.cos(hi_u).clamp_min(0) / torch.sin(hi_u).clamp_min(1e-300)  # cot u_{k+1} where u_{k+1} > 0
    upper = torch.where(lo_u < 0, margin * torch.log1p(du * cot_lo), inf)
    lower = torch.where(hi_u > 0, -margin * torch.log1p(du * cot_hi), -inf)
    return lower, upper


def monotone_height(x: torch.Tensor, lower: torch.Tensor, upper: torch.Tensor) -> torch.Tensor:
    """(B, U) unbounded log-like a3 values at the knots -> (B, U) values whose knot-to-knot increments obey the knots'
    ``height_increment_bounds`` (``lower``, ``upper``, each (U-1,), of x's dtype). Anchored at the first knot (the
    apex); each increment d is kept as is in its harmless direction and squashed smoothly (b tanh(d / b), identity
    to first order) toward the bound b in the harmful one, then summed back. Any map applied afterwards that is
    increasing with slope below 1 (``SurfaceHeads``: a3 = prior (1 - r + 2 r sigmoid(x)), whose log has slope < 1
    for r < 1) keeps every increment of log a3 of the same sign and no larger, so the row height a3(u) sin u is
    strictly increasing in u for every input x."""
    if x.shape[1] < 2:
        return x
    d = torch.diff(x, dim=1)
    up = torch.where(torch.isfinite(upper), upper, torch.ones_like(upper)).clamp_min(1e-30)
    lo = torch.where(torch.isfinite(lower), -lower, torch.ones_like(lower)).clamp_min(1e-30)
    d = torch.where((d > 0) & torch.isfinite(upper), up * torch.tanh(d / up), d)
    d = torch.where((d < 0) & torch.isfinite(lower), lo * torch.tanh(d / lo), d)
    return torch.cat([x[:, :1], x[:, :1] + torch.cumsum(d, dim=1)], dim=1)


def superquadric_points(params: PrimitiveParams, u: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """Vertices (B, V, 3) of the posed primitive on the grid u (n_u,) x v (n_v,), in the fixed
    vertex order of ``ndm.model.topology`` (pole rows collapsed, so V = n_u*n_v minus n_v-1 per pole).

    With u (B, n_u) and ``params.u_knots`` (B, U), each sample has its own rows (several surfaces sampled as one
    batch, ``PrimitiveParams.concatenate``); their poles must then be the same."""
    dtype = params.a1.dtype
    u, v = u.to(dtype), v.to(dtype)
    names = ("a1", "a2", "a3", "exo", "eyo") + (() if params.a1_septal is None else ("a1_septal",))
    functions = torch.stack([getattr(params, name) for name in names], 1)  # (B, F, U): one interpolation for all
    at = dict(zip(names, interpolate_knots(functions, params.u_knots.to(dtype), u)[..., None].unbind(1)))
    rows = u if u.dim() == 2 else u[None]  # (B or 1, n_u)
    cu, su = torch.cos(rows)[:, :, None], torch.sin(rows)[:, :, None]  # at[name]: (B, n_u, 1)
    cv, sv = torch.cos(v)[None, None, :], torch.sin(v)[None, None, :]
    a0 = params.a0[:, None, None]
    if params.a1_septal is None:
        x_scale = at["a1"] * cv
    else:
        septal = cv.clamp(max=0)
        if params.septal_power is not None:  # cos v |cos v|^(p - 1) on the septal half
            septal = septal * septal.abs().clamp_min(1e-12).pow(params.septal_power.to(dtype)[:, None, None] - 1)
        x_scale = at["a1"] * cv.clamp(min=0) + at["a1_septal"] * septal
    x = a0 * x_scale * cu + at["exo"]
    y = a0 * at["a2"] * cu * sv + at["eyo"]
    z = (a0 * at["a3"] * su).expand_as(y)
    local = collapse(torch.stack([x.expand_as(y), y, z], -1), rows[0])  # (B, V, 3)
    rot = quaternion_to_matrix(params.quaternion)  # (B, 3, 3)
    return local @ rot.transpose(1, 2) + params.centre[:, None, :]
