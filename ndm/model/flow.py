"""Conditional NODE local deformation (as in Neural Mesh Flow), invertible by integrating backwards.

Each block integrates dx/dt = W_out( tanh(W_2 tanh(W_1 x)) * tanh(W_z z) ) over t in [0, T]
(``flow.time``, normalised units per unit time): the point MLP's hidden features are gated elementwise
by tanh(Linear(z)), constant in t. Blocks are applied in sequence; ``inverse`` runs them in reverse
order from t = T to 0. Solver, steps, adjoint and tolerances come from ``FlowConfig``.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn
from torchdiffeq import odeint, odeint_adjoint

from ndm.model.config import FlowConfig

FIXED_STEP_METHODS = ("euler", "midpoint", "rk4")
"""The fixed-step torchdiffeq solvers a flow can be integrated with (1, 2 and 4 evaluations a step)."""


class VelocityField(nn.Module):
    """Gated MLP velocity of one block: points (B, V, 3), gate (B, 1, H) -> velocity (B, V, 3).

    Points enter the first layer multiplied by ``input_scale`` (1 / length, normalised units): with the
    default initialisation, 1 keeps the first layer's tanh near its linear range over the whole heart, so
    the field is close to a polynomial of low degree; larger values let it bend on shorter lengths."""

    def __init__(self, latent: int, hidden: int, out_std: float, input_scale: float = 1.0):
        super().__init__()
        self.input_scale = input_scale
        self.lin1, self.lin2 = nn.Linear(3, hidden), nn.Linear(hidden, hidden)
        self.gate = nn.Linear(latent, hidden)
        self.out = nn.Linear(hidden, 3)
        nn.init.normal_(self.out.weight, std=out_std)  # near-identity flow at initialisation
        nn.init.zeros_(self.out.bias)

    def velocity(self, x: torch.Tensor, gate: torch.Tensor) -> torch.Tensor:
        return self.out(torch.tanh(self.lin2(torch.tanh(self.lin1(x * self.input_scale)))) * gate)


class _ConditionedField(nn.Module):
    """The ODE right-hand side f(t, x) of one field for one fixed gate (B, 1, H)."""

    def __init__(self, field: VelocityField, gate: torch.Tensor):
        super().__init__()
        self.field, self.gate = field, gate

    def forward(self, t: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
        return self.field.velocity(x, self.gate)


class _StackedField(nn.Module):
    """The right-hand sides of S fields evaluated as one batched product: x (S, B, V, 3) -> (S, B, V, 3), field s
    with its gate (B, 1, H) on x[s]. Arithmetically the S calls of :meth:`VelocityField.velocity`, with a third of
    the operations (refinement iterates on small meshes, where each operation's overhead dominates)."""

    def __init__(self, fields: Sequence[VelocityField], gates: Sequence[torch.Tensor]):
        super().__init__()
        self.layers = [(torch.stack([lin.weight.T for lin in linears])[:, None],
                        torch.stack([lin.bias for lin in linears])[:, None, None])
                       for linears in zip(*((f.lin1, f.lin2, f.out) for f in fields))]
        like = self.layers[0][0]
        self.scale = torch.tensor([f.input_scale for f in fields], dtype=like.dtype,
                                  device=like.device)[:, None, None, None]
        self.gate = torch.stack(list(gates))  # (S, B, 1, H)

    def forward(self, t: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
        (w1, b1), (w2, b2), (w_out, b_out) = self.layers
        hidden = torch.tanh(torch.tanh(x * self.scale @ w1 + b1) @ w2 + b2) * self.gate
        return hidden @ w_out + b_out


class NODEFlow(nn.Module):
    """``flow.blocks`` conditional NODE blocks of one surface."""

    def __init__(self, latent: int, config: FlowConfig):
        super().__init__()
        self.config = config
        self.fields = nn.ModuleList([VelocityField(latent, config.hidden, config.init_std, config.input_scale)
                                     for _ in range(config.blocks)])

    def _integrate(self, block: int, x: torch.Tensor, z: torch.Tensor, reverse: bool,
                   steps: int | None = None, method: str = "rk4") -> torch.Tensor:
        cfg = self.config
        field, gate = self.fields[block], self.gate(block, z)
        func = _ConditionedField(field, gate)
        t = torch.tensor([cfg.time, 0.0] if reverse else [0.0, cfg.time], dtype=x.dtype, device=x.device)
        solver = cfg.solver if steps is None else fixed_step_method(method)
        kwargs: dict = {"method": solver}
        if solver in FIXED_STEP_METHODS:
            kwargs["options"] = {"step_size": cfg.time / (cfg.steps if steps is None else steps)}
        else:
            kwargs.update(rtol=cfg.rtol, atol=cfg.atol)
        if cfg.adjoint:
            params = tuple(field.parameters()) + ((gate,) if gate.requires_grad else ())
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

    def gate(self, block: int, z: torch.Tensor) -> torch.Tensor:
        """(B, 1, H) gate tanh(W_z z) of block ``block`` for codes z (B, latent)."""
        return torch.tanh(self.fields[block].gate(z))[:, None, :]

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
        func = _StackedField([flow.fields[block] for flow in flows], [flow.gate(block, z) for flow in flows])
        x = odeint(func, x, t, method=fixed_step_method(method), options={"step_size": config.time / steps})[-1]
    return x


def fixed_step_method(method: str) -> str:
    """``method`` if it is one of ``FIXED_STEP_METHODS``, else a ValueError naming them."""
    if method not in FIXED_STEP_METHODS:
        raise ValueError(f"fixed-step flow method must be one of {', '.join(FIXED_STEP_METHODS)}, not {method!r}")
    return method
