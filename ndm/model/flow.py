"""Conditional NODE local deformation (as in Neural Mesh Flow), invertible by integrating backwards.

Each block integrates dx/dt = W_out( tanh(W_2 h_1 + b_2 + S_2 z) * tanh(W_z z) ) + b_out, with
h_1 = tanh(W_1 x + b_1 + S_1 z), over t in [0, T] (``flow.time``, normalised units per unit time): the code z
gates the last hidden layer elementwise and, with ``flow.conditioning: every_layer``, also shifts both hidden
layers (S_1 = S_2 = 0 with "gate"). z is constant in t, so each subject's velocity is a smooth field of x and the
map a diffeomorphism. With ``flow.data_widths`` the first layer also reads a ``feature_volume`` of the input cloud's
points of the flow's surface, tabulated once per cloud and interpolated by cubic B-splines (fixed in t, smooth in x),
so the map stays a diffeomorphism. Blocks are applied in sequence; ``inverse`` runs them in reverse order from t = T
to 0. Solver, steps, adjoint and tolerances come from ``FlowConfig``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import torch
from torch import nn
from torchdiffeq import odeint, odeint_adjoint

from ndm.model.config import FlowConfig

FIXED_STEP_METHODS = ("euler", "midpoint", "rk4")
"""The fixed-step torchdiffeq solvers a flow can be integrated with (1, 2 and 4 evaluations a step)."""


#: Added to the kernel density in the denominator of ``feature_volume``'s mean offset, so that the offset fades to
#: zero, smoothly, far from every point (where the density is far below it).
DENSITY_FLOOR = 0.05
#: Half-width (normalised units) of the cube over which a data-reading flow tabulates the cloud's features: the
#: cloud fills [-extent, extent]^3 (0.85 by default) and the meshes stay near it; outside, the border values hold.
FEATURE_HALF_WIDTH = 1.1


class FieldCondition(NamedTuple):
    """What a shape code fixes in one velocity field for a batch, each (B, 1, H) or, alike for every code, (1, 1, H):
    the two hidden layers' biases (b_1 + S_1 z, b_2 + S_2 z) and the gate tanh(W_z z); and, for a data-reading field,
    its ``feature_volume`` of the input cloud as the ``slice_mosaic`` it is read from (B, C, H', W') and that volume's
    nodes per axis G (None and 0 for the others)."""

    bias1: torch.Tensor
    bias2: torch.Tensor
    gate: torch.Tensor
    mosaic: torch.Tensor | None = None
    grid: int = 0


#: The 8 corners of a lattice cell, as 0/1 offsets along x, y, z.
_CORNERS = torch.tensor([[(corner >> axis) & 1 for axis in range(3)] for corner in range(8)])


def feature_volume(points: torch.Tensor, weights: torch.Tensor, widths: Sequence[float], grid: int) -> torch.Tensor:
    """What a data-reading field knows of the input cloud, tabulated once per cloud at the nodes X of a ``grid``^3
    lattice over [-``FEATURE_HALF_WIDTH``, +]^3 (each velocity evaluation only interpolates it, ``sample_volume``).

    Per Gaussian width w: the kernel density d(X) = sum_j weight_j k(X - p_j), k(r) = exp(-|r|^2 / (2 w^2)), as
    d / (1 + d), and the kernel-weighted mean offset from X to the points, (sum_j weight_j k(X - p_j) (p_j - X)) /
    (d + ``DENSITY_FLOOR``) / w (zero, smoothly, far from every point). The sums are computed as a convolution: the
    weighted points (1, x, y, z) are splatted trilinearly onto the lattice and blurred by the separable Gaussian
    (which widens k by the lattice's linear hat, variance h^2 / 6 per axis, h the node spacing).

    points (B, N, 3), weights (..., B, N) (e.g. 1 for the points of one surface), widths in normalised units ->
    (..., B, 4 len(widths), grid, grid, grid), node [d, h, w] at (x_w, y_h, z_d).
    """
    spacing = 2.0 * FEATURE_HALF_WIDTH / (grid - 1)
    position = ((points + FEATURE_HALF_WIDTH) / spacing).clamp(0.0, grid - 1.0)  # continuous node index (B, N, 3)
    base = position.floor().clamp(max=grid - 2)
    fraction = position - base
    lead = weights.shape[:-2]
    moments = torch.cat([torch.ones_like(points[..., :1]), points], dim=-1)  # (B, N, 4)
    splat = points.new_zeros(*weights.shape[:-1], 4, grid ** 3)
    for offset in _CORNERS.to(device=points.device, dtype=points.dtype):
        share = torch.where(offset.bool(), fraction, 1.0 - fraction).prod(-1)  # (B, N)
        node = (base + offset).long()
        flat = (node[..., 2] * grid + node[..., 1]) * grid + node[..., 0]  # (B, N)
        values = (weights * share)[..., None, :] * moments.transpose(-1, -2)  # (..., B, 4, N)
        splat.scatter_add_(-1, flat.expand(*values.shape[:-2], -1)[..., None, :].expand_as(values), values)
    splat = splat.reshape(-1, 4, grid, grid, grid)
    axis = torch.linspace(-FEATURE_HALF_WIDTH, FEATURE_HALF_WIDTH, grid, dtype=points.dtype, device=points.device)
    zz, yy, xx = torch.meshgrid(axis, axis, axis, indexing="ij")
    nodes = torch.stack([xx, yy, zz])  # (3, G, G, G)
    features = []
    for width in widths:
        radius = max(1, math.ceil(3.0 * width / spacing))
        taps = torch.exp(-0.5 * (torch.arange(-radius, radius + 1, dtype=points.dtype, device=points.device)
                                 * spacing / width) ** 2)
        blurred = splat
        for dim in range(3):
            shape = [1, 1, 1]
            shape[dim] = taps.numel()
            padding = [0, 0, 0]
            padding[dim] = radius
            blurred = torch.nn.functional.conv3d(blurred, taps.reshape(1, 1, *shape).expand(4, 1, *shape),
                                                 padding=tuple(padding), groups=4)
        density, first = blurred[:, :1], blurred[:, 1:]
        features += [(first - density * nodes) / ((density + DENSITY_FLOOR) * width), density / (1.0 + density)]
    return torch.cat(features, dim=1).reshape(*lead, points.shape[0], 4 * len(widths), grid, grid, grid)


#: The four lattice nodes a cubic B-spline reads along an axis, as offsets from the node below the point.
_TAPS = (-1.0, 0.0, 1.0, 2.0)


def _slices_per_row(grid: int) -> int:
    """How many z-slices of a ``grid``^3 lattice a row of its ``slice_mosaic`` holds: ceil(sqrt(G)), a near-square
    image, whose pixel coordinates float32 rounds least."""
    return math.ceil(math.sqrt(grid))


def slice_mosaic(volume: torch.Tensor) -> torch.Tensor:
    """The z-slices of ``volume`` (..., C, G, G, G) laid side by side as 2-D images (..., C, R (G + 1), K (G + 1)),
    K = ``_slices_per_row`` a row, R = ceil(G / K) rows, each slice with its last row and column repeated (so a
    bilinear lookup at a slice's border reads nothing of its neighbour); what ``sample_mosaic`` reads."""
    lead, channels, grid = volume.shape[:-4], volume.shape[-4], volume.shape[-1]
    per_row = _slices_per_row(grid)
    rows = math.ceil(grid / per_row)
    slices = torch.nn.functional.pad(volume.reshape(-1, channels, grid, grid, grid), (0, 1, 0, 1, 0, 0), mode="replicate")
    slices = torch.nn.functional.pad(slices, (0, 0, 0, 0, 0, rows * per_row - grid))  # empty tiles, never read
    side = grid + 1
    return (slices.reshape(-1, channels, rows, per_row, side, side).permute(0, 1, 2, 4, 3, 5)
            .reshape(*lead, channels, rows * side, per_row * side))


def sample_volume(volume: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
    """Cubic B-spline interpolation of ``feature_volume`` ``volume`` (..., B, C, G, G, G) at x (..., B, V, 3) ->
    (..., B, V, C); constant beyond the lattice's border (``sample_mosaic`` of its ``slice_mosaic``).

    Twice continuously differentiable in x, so the flow is a smooth map at every scale: trilinear interpolation
    (continuous, with a kink at every lattice plane) let the RV's apex fan, whose first ring lies about 1 mm from the
    pole, fold where a kink crossed it (self-intersections on 1-5 of 60 test RVs). Reproduces linear fields exactly.
    """
    return sample_mosaic(slice_mosaic(volume), volume.shape[-1], x)


def sample_mosaic(mosaic: torch.Tensor, grid: int, x: torch.Tensor) -> torch.Tensor:
    """``sample_volume`` of the volume of ``grid``^3 nodes whose ``slice_mosaic`` is ``mosaic`` (..., B, C, H', W'), at
    x (..., B, V, 3) -> (..., B, V, C).

    16 bilinear lookups a point in one 2-D ``grid_sample``: along z the spline's four nodes, each one slice with its
    B-spline weight; in each slice two lookups along x and two along y, each between two nodes at the offset that makes
    the bilinear weights the spline's (Sigg and Hadwiger, GPU Gems 2, ch. 20). The same sum as 8 trilinear lookups in
    a 3-D ``grid_sample``, in about two thirds of the time at the output grid and with a backward pass a third
    shorter, on a CPU, where PyTorch's 2-D sampler is vectorised and its 3-D one is not (docs/benchmarks.md).
    """
    lead, n = x.shape[:-2], x.shape[-2]
    per_row, side = _slices_per_row(grid), grid + 1
    spacing = 2.0 * FEATURE_HALF_WIDTH / (grid - 1)
    index = ((x + FEATURE_HALF_WIDTH) / spacing).clamp(0.0, grid - 1.0)  # continuous node index
    cell = index.detach().floor()
    f = index - cell
    w0, w1 = (1 - f) ** 3 / 6, (3 * f ** 3 - 6 * f ** 2 + 4) / 6  # B-spline weights of the 4 nodes
    w2, w3 = (-3 * f ** 3 + 3 * f ** 2 + 3 * f + 1) / 6, f ** 3 / 6
    g0 = (w0 + w1)[..., :2]
    lookups = torch.stack([cell[..., :2] - 1 + w1[..., :2] / g0, cell[..., :2] + 1 + w3[..., :2] / (1 - g0)],
                          dim=-2).clamp(0.0, grid - 1.0)  # (..., V, 2 lookups, 2 axes x y) node index in a slice
    weights_xy = torch.stack([g0, 1 - g0], dim=-2)  # (..., V, 2, 2)
    slices = (cell[..., 2:] + torch.tensor(_TAPS, dtype=x.dtype, device=x.device)).clamp(0.0, grid - 1.0)  # (..., V, 4)
    weights_z = torch.stack([w0[..., 2], w1[..., 2], w2[..., 2], w3[..., 2]], dim=-1)
    row = torch.div(slices, per_row, rounding_mode="floor")
    height, width = mosaic.shape[-2:]
    u = ((slices - row * per_row) * side)[..., :, None, None] + lookups[..., None, None, :, 0]  # (..., V, 4, 1, 2)
    v = (row * side)[..., :, None, None] + lookups[..., None, :, None, 1]  # (..., V, 4, 2, 1)
    positions = torch.stack(torch.broadcast_tensors(u * (2.0 / (width - 1)) - 1.0, v * (2.0 / (height - 1)) - 1.0),
                            dim=-1)  # (..., V, 4, 2, 2, 2) in [-1, 1]
    weights = weights_z[..., :, None, None] * weights_xy[..., None, :, None, 1] * weights_xy[..., None, None, :, 0]
    images = mosaic.reshape(-1, *mosaic.shape[-3:])
    sampled = torch.nn.functional.grid_sample(images, positions.reshape(len(images), 1, n * 16, 2), mode="bilinear",
                                              padding_mode="border", align_corners=True)  # (L, C, 1, 16 V)
    sampled = sampled.reshape(*lead, mosaic.shape[-3], n, 16)
    return (sampled * weights.reshape(*lead, 1, n, 16)).sum(-1).movedim(-2, -1)


class VelocityField(nn.Module):
    """Conditioned MLP velocity of one block: points (B, V, 3), ``FieldCondition`` -> velocity (B, V, 3).

    Points enter the first layer multiplied by ``input_scale`` (1 / length, normalised units): with the
    default initialisation, 1 keeps the first layer's tanh near its linear range over the whole heart, so
    the field is close to a polynomial of low degree; larger values let it bend on shorter lengths.
    ``conditioning`` (``FLOW_CONDITIONINGS``): "gate", the code gates the last hidden layer only, so a subject's
    velocity is a mix of H fixed fields; "every_layer", the code also shifts both hidden layers, so the fields
    themselves depend on it (the same cost per point: the shifts are computed once per code).
    ``data_widths`` (empty: off): the first layer also reads the condition's ``feature_volume`` of the input cloud
    (at these widths), through weights that start at zero (so a field that learns to read the
    cloud starts as one that does not).
    """

    def __init__(self, latent: int, hidden: int, out_std: float, input_scale: float = 1.0,
                 conditioning: str = "gate", data_widths: Sequence[float] = ()):
        super().__init__()
        self.input_scale = input_scale
        self.data_widths = tuple(data_widths)
        self.lin1, self.lin2 = nn.Linear(3, hidden), nn.Linear(hidden, hidden)
        self.data = nn.Linear(4 * len(self.data_widths), hidden, bias=False) if self.data_widths else None
        if self.data is not None:
            nn.init.zeros_(self.data.weight)
        self.gate = nn.Linear(latent, hidden)
        self.shift = nn.Linear(latent, 2 * hidden) if conditioning == "every_layer" else None
        self.out = nn.Linear(hidden, 3)
        nn.init.normal_(self.out.weight, std=out_std)  # near-identity flow at initialisation
        nn.init.zeros_(self.out.bias)

    def condition(self, z: torch.Tensor, volume: torch.Tensor | None = None) -> FieldCondition:
        """The ``FieldCondition`` of codes z (B, latent) (the biases (1, 1, H) when the code does not shift them) and,
        for a data-reading field, the input cloud's ``feature_volume`` (B, C, G, G, G) (required then: a
        ValueError without it)."""
        if self.data is not None and volume is None:
            raise ValueError("this flow reads the input cloud (model flow.data_widths); pass the points and labels")
        reading = (slice_mosaic(volume), volume.shape[-1]) if self.data is not None else ()
        gate = torch.tanh(self.gate(z))[:, None, :]
        if self.shift is None:
            return FieldCondition(self.lin1.bias[None, None], self.lin2.bias[None, None], gate, *reading)
        shift1, shift2 = self.shift(z)[:, None, :].chunk(2, dim=-1)
        return FieldCondition(self.lin1.bias + shift1, self.lin2.bias + shift2, gate, *reading)

    def velocity(self, x: torch.Tensor, condition: FieldCondition) -> torch.Tensor:
        first = x * self.input_scale @ self.lin1.weight.T + condition.bias1
        if condition.mosaic is not None:
            first = first + sample_mosaic(condition.mosaic, condition.grid, x) @ self.data.weight.T
        hidden = torch.tanh(first)
        return self.out(torch.tanh(hidden @ self.lin2.weight.T + condition.bias2) * condition.gate)


class _ConditionedField(nn.Module):
    """The ODE right-hand side f(t, x) of one field for one fixed ``FieldCondition``."""

    def __init__(self, field: VelocityField, condition: FieldCondition):
        super().__init__()
        self.field, self.condition = field, condition

    def forward(self, t: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
        return self.field.velocity(x, self.condition)


class _StackedField(nn.Module):
    """The right-hand sides of S fields evaluated as one batched product: x (S, B, V, 3) -> (S, B, V, 3), field s
    with its ``FieldCondition`` on x[s]. Arithmetically the S calls of :meth:`VelocityField.velocity`, with a third
    of the operations (refinement iterates on small meshes, where each operation's overhead dominates)."""

    def __init__(self, fields: Sequence[VelocityField], conditions: Sequence[FieldCondition]):
        super().__init__()
        self.w1, self.w2, self.w_out = (torch.stack([lin.weight.T for lin in linears])[:, None]
                                        for linears in zip(*((f.lin1, f.lin2, f.out) for f in fields)))
        self.b_out = torch.stack([f.out.bias for f in fields])[:, None, None]
        self.bias1, self.bias2, self.gate = (torch.stack([c[part] for c in conditions])
                                             for part in range(3))  # (S, B, 1, H)
        self.scale = torch.tensor([f.input_scale for f in fields], dtype=self.w1.dtype,
                                  device=self.w1.device)[:, None, None, None]
        self.mosaic, self.grid = None, conditions[0].grid
        if conditions[0].mosaic is not None:  # each field its own surface's volume of the one cloud
            self.mosaic = torch.stack([c.mosaic for c in conditions])  # (S, B, C, H', W')
            self.w_data = torch.stack([f.data.weight.T for f in fields])[:, None]

    def forward(self, t: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
        first = x * self.scale @ self.w1 + self.bias1
        if self.mosaic is not None:
            first = first + sample_mosaic(self.mosaic, self.grid, x) @ self.w_data
        hidden = torch.tanh(first)
        return torch.tanh(hidden @ self.w2 + self.bias2) * self.gate @ self.w_out + self.b_out


class NODEFlow(nn.Module):
    """``flow.blocks`` conditional NODE blocks of one surface."""

    def __init__(self, latent: int, config: FlowConfig):
        super().__init__()
        self.config = config
        self.fields = nn.ModuleList([VelocityField(latent, config.hidden, config.init_std, config.input_scale,
                                                   config.conditioning, config.data_widths)
                                     for _ in range(config.blocks)])

    def _integrate(self, block: int, x: torch.Tensor, z: torch.Tensor, reverse: bool,
                   steps: int | None = None, method: str = "rk4", volume: torch.Tensor | None = None) -> torch.Tensor:
        cfg = self.config
        field, condition = self.fields[block], self.fields[block].condition(z, volume)
        func = _ConditionedField(field, condition)
        t = torch.tensor([cfg.time, 0.0] if reverse else [0.0, cfg.time], dtype=x.dtype, device=x.device)
        solver = cfg.solver if steps is None else fixed_step_method(method)
        kwargs: dict = {"method": solver}
        if solver in FIXED_STEP_METHODS:
            kwargs["options"] = {"step_size": cfg.time / (cfg.steps if steps is None else steps)}
        else:
            kwargs.update(rtol=cfg.rtol, atol=cfg.atol)
        if cfg.adjoint:
            params = tuple(field.parameters()) + tuple(c for c in condition[:3] if c.requires_grad)
            return odeint_adjoint(func, x, t, adjoint_params=params, **kwargs)[-1]
        return odeint(func, x, t, **kwargs)[-1]

    def forward(self, x: torch.Tensor, z: torch.Tensor, steps: int | None = None, method: str = "rk4",
                volume: torch.Tensor | None = None) -> torch.Tensor:
        """Deform x (B, V, 3) conditioned on z (B, latent) (and, for a data-reading flow, on the input cloud's
        ``feature_volume`` (B, C, G, G, G)) -> (B, V, 3).

        ``steps``: integrate each block with this many steps of the fixed-step ``method`` (``FIXED_STEP_METHODS``)
        instead of the configured solver (an approximation of the same flow, e.g. while test-time refinement
        iterates); None: the configured solver."""
        for block in range(len(self.fields)):
            x = self._integrate(block, x, z, reverse=False, steps=steps, method=method, volume=volume)
        return x

    def inverse(self, y: torch.Tensor, z: torch.Tensor, volume: torch.Tensor | None = None) -> torch.Tensor:
        """Undo ``forward``: y (B, V, 3) -> x (B, V, 3) (exact up to the solver's error)."""
        for block in reversed(range(len(self.fields))):
            y = self._integrate(block, y, z, reverse=True, volume=volume)
        return y


def integrate_together(flows: Sequence[NODEFlow], x: torch.Tensor, z: torch.Tensor, steps: int,
                       method: str = "rk4", volumes: Sequence[torch.Tensor] | None = None) -> torch.Tensor:
    """Each flow of ``flows`` (S of one ``FlowConfig``, blocks in order) applied to its own points by ``steps`` steps
    of the fixed-step ``method``, all in one batched ODE: x (S, B, V, 3), codes z (B, latent) -> (S, B, V, 3);
    ``volumes``: each data-reading flow's ``feature_volume`` (B, C, G, G, G). Equal to
    ``torch.stack([flows[s](x[s], z, steps, method, volumes[s]) for s in range(S)])`` up to rounding; gradients by
    direct back-propagation through the steps (never the adjoint: its memory saving does not matter for a few
    steps)."""
    config = flows[0].config
    t = torch.tensor([0.0, config.time], dtype=x.dtype, device=x.device)
    volumes = volumes or [None] * len(flows)
    for block in range(config.blocks):
        fields = [flow.fields[block] for flow in flows]
        func = _StackedField(fields, [field.condition(z, volume) for field, volume in zip(fields, volumes)])
        x = odeint(func, x, t, method=fixed_step_method(method), options={"step_size": config.time / steps})[-1]
    return x


def fixed_step_method(method: str) -> str:
    """``method`` if it is one of ``FIXED_STEP_METHODS``, else a ValueError naming them."""
    if method not in FIXED_STEP_METHODS:
        raise ValueError(f"fixed-step flow method must be one of {', '.join(FIXED_STEP_METHODS)}, not {method!r}")
    return method
