"""Conditional NODE local deformation (as in Neural Mesh Flow), invertible by integrating backwards.

Each block integrates dx/dt = W_out( tanh(W_2 h_1 + b_2 + S_2 z) * tanh(W_z z) ) + b_out, with
h_1 = tanh(W_1 x + b_1 + S_1 z), over t in [0, T] (``flow.time``, normalised units per unit time): the code z
gates the last hidden layer elementwise and, with ``flow.conditioning: every_layer``, also shifts both hidden
layers (S_1 = S_2 = 0 with "gate"). z is constant in t, so each subject's velocity is a smooth field of x and the
map a diffeomorphism. Blocks are applied in sequence; ``inverse`` runs them in reverse order from t = T to 0.
Solver, steps, adjoint and tolerances come from ``FlowConfig``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import torch
from torch import nn
from torchdiffeq import odeint, odeint_adjoint

from ndm.model.config import FlowConfig

FIXED_STEP_METHODS = ("euler", "midpoint", "rk4")
"""The fixed-step torchdiffeq solvers a flow can be integrated with (1, 2 and 4 evaluations a step)."""


class FieldCondition(NamedTuple):
    """What a shape code fixes in one velocity field for a batch, each (B, 1, H) or, alike for every code, (1, 1, H):
    the two hidden layers' biases (b_1 + S_1 z, b_2 + S_2 z) and the gate tanh(W_z z)."""

    bias1: torch.Tensor
    bias2: torch.Tensor
    gate: torch.Tensor


class VelocityField(nn.Module):
    """Conditioned MLP velocity of one block: points (B, V, 3), ``FieldCondition`` -> velocity (B, V, 3).

    Points enter the first layer multiplied by ``input_scale`` (1 / length, normalised units): with the
    default initialisation, 1 keeps the first layer's tanh near its linear range over the whole heart, so
    the field is close to a polynomial of low degree; larger values let it bend on shorter lengths.
    ``conditioning`` (``FLOW_CONDITIONINGS``): "gate", the code gates the last hidden layer only, so a subject's
    velocity is a mix of H fixed fields; "every_layer", the code also shifts both hidden layers, so the fields
    themselves depend on it (the same cost per point: the shifts are computed once per code)."""

    def __init__(self, latent: int, hidden: int, out_std: float, input_scale: float = 1.0,
                 conditioning: str = "gate"):
        super().__init__()
        self.input_scale = input_scale
        self.lin1, self.lin2 = nn.Linear(3, hidden), nn.Linear(hidden, hidden)
        self.gate = nn.Linear(latent, hidden)
        self.shift = nn.Linear(latent, 2 * hidden) if conditioning == "every_layer" else None
        self.out = nn.Linear(hidden, 3)
        nn.init.normal_(self.out.weight, std=out_std)  # near-identity flow at initialisation
        nn.init.zeros_(self.out.bias)

    def condition(self, z: torch.Tensor) -> FieldCondition:
        """The ``FieldCondition`` of codes z (B, latent) (the biases (1, 1, H) when the code does not shift them)."""
        gate = torch.tanh(self.gate(z))[:, None, :]
        if self.shift is None:
            return FieldCondition(self.lin1.bias[None, None], self.lin2.bias[None, None], gate)
        shift1, shift2 = self.shift(z)[:, None, :].chunk(2, dim=-1)
        return FieldCondition(self.lin1.bias + shift1, self.lin2.bias + shift2, gate)

    def velocity(self, x: torch.Tensor, condition: FieldCondition) -> torch.Tensor:
        hidden = torch.tanh(x * self.input_scale @ self.lin1.weight.T + condition.bias1)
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
        self.bias1, self.bias2, self.gate = (torch.stack(list(part)) for part in zip(*conditions))  # (S, B, 1, H)
        self.scale = torch.tensor([f.input_scale for f in fields], dtype=self.w1.dtype,
                                  device=self.w1.device)[:, None, None, None]

    def forward(self, t: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
        hidden = torch.tanh(x * self.scale @ self.w1 + self.bias1)
        return torch.tanh(hidden @ self.w2 + self.bias2) * self.gate @ self.w_out + self.b_out


class NODEFlow(nn.Module):
    """``flow.blocks`` conditional NODE blocks of one surface."""

    def __init__(self, latent: int, config: FlowConfig):
        super().__init__()
        self.config = config
        self.fields = nn.ModuleList([VelocityField(latent, config.hidden, config.init_std, config.input_scale,
                                                   config.conditioning) for _ in range(config.blocks)])

    def _integrate(self, block: int, x: torch.Tensor, z: torch.Tensor, reverse: bool,
                   steps: int | None = None, method: str = "rk4") -> torch.Tensor:
        cfg = self.config
        field, condition = self.fields[block], self.fields[block].condition(z)
        func = _ConditionedField(field, condition)
        t = torch.tensor([cfg.time, 0.0] if reverse else [0.0, cfg.time], dtype=x.dtype, device=x.device)
        solver = cfg.solver if steps is None else fixed_step_method(method)
        kwargs: dict = {"method": solver}
        if solver in FIXED_STEP_METHODS:
            kwargs["options"] = {"step_size": cfg.time / (cfg.steps if steps is None else steps)}
        else:
            kwargs.update(rtol=cfg.rtol, atol=cfg.atol)
        if cfg.adjoint:
            params = tuple(field.parameters()) + tuple(c for c in condition if c.requires_grad)
            return odeint_adjoint(func, x, t, adjoint_params=params, **kwargs)[-1]
        return odeint(func, x, t, **kwargs)[-1]

    def forward(self, x: torch.Tensor, z: torch.Tensor, steps: int | None = None, method: str = "rk4") -> torch.Tensor:
        """Deform x (B, V, 3) conditioned on z (B, latent) -> (B, V, 3).

        ``steps``: integrate each block with this many steps of the fixed-step ``method`` (``FIXED_STEP_METHODS``)
        instead of the configured solver (an approximation of the same flow, e.g. while test-time refinement
        iterates); None: the configured solver."""
        for block in range(len(self.fields)):
            x = self._integrate(block, x, z, reverse=False, steps=steps, method=method)
        return x

    def inverse(self, y: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        """Undo ``forward``: y (B, V, 3) -> x (B, V, 3) (exact up to the solver's error)."""
        for block in reversed(range(len(self.fields))):
            y = self._integrate(block, y, z, reverse=True)
        return y


def integrate_together(flows: Sequence[NODEFlow], x: torch.Tensor, z: torch.Tensor, steps: int,
                       method: str = "rk4") -> torch.Tensor:
    """Each flow of ``flows`` (S of one ``FlowConfig``, blocks in order) applied to its own points by ``steps`` steps
    of the fixed-step ``method``, all in one batched ODE: x (S, B, V, 3), codes z (B, latent) -> (S, B, V, 3). Equal
    to ``torch.stack([flows[s](x[s], z, steps, method) for s in range(S)])`` up to rounding; gradients by direct
    back-propagation through the steps (never the adjoint: its memory saving does not matter for a few steps)."""
    config = flows[0].config
    t = torch.tensor([0.0, config.time], dtype=x.dtype, device=x.device)
    for block in range(config.blocks):
        fields = [flow.fields[block] for flow in flows]
        func = _StackedField(fields, [field.condition(z) for field in fields])
        x = odeint(func, x, t, method=fixed_step_method(method), options={"step_size": config.time / steps})[-1]
    return x


def fixed_step_method(method: str) -> str:
    """``method`` if it is one of ``FIXED_STEP_METHODS``, else a ValueError naming them."""
    if method not in FIXED_STEP_METHODS:
        raise ValueError(f"fixed-step flow method must be one of {', '.join(FIXED_STEP_METHODS)}, not {method!r}")
    return method
