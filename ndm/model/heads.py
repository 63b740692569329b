"""Per-surface decoder heads: small MLPs from the shape code z to the primitive's parameters.

Every head is bounded around its surface's prior (see ``HeadConfig``) and its last layer is
initialised with tiny weights and zero bias, so the untrained model outputs the prior shape. A head
whose MSL stage is not yet enabled is not run: its parameter takes the prior value (centre = prior
centre, a0 = prior, rotation = the canonical prior orientation, ratios = prior, offsets = 0).
"""

from __future__ import annotations

import torch
from torch import nn

from ndm.model.config import NDMConfig
from ndm.model.primitive import PrimitiveParams, height_increment_bounds, monotone_height, quaternion_multiply
from ndm.model.stages import enabled
from ndm.model.topology import grid_uv

RATIOS = ("a1", "a2", "a3", "a1_septal")
FUNCTIONS = RATIOS + ("exo", "eyo")


def cosine_basis(n_knots: int, n_basis: int) -> torch.Tensor:
    """(n_knots, K) smooth basis over the knots: cos(k pi t), t in [0, 1], k = 0..K-1 (K = min(n_basis,
    n_knots)). The heads predict K coefficients per parameter function, so the functions are smooth in u
    by construction; K = n_knots gives one free value per u-row (the DCT basis, any function)."""
    k = min(n_basis, n_knots)
    t = torch.linspace(0.0, 1.0, n_knots)[:, None]
    return torch.cos(torch.pi * t * torch.arange(k)[None, :])


class SurfaceHeads(nn.Module):
    """Heads of one surface: z (B, latent) -> ``PrimitiveParams`` at U = n_u knots."""

    def __init__(self, surface: str, config: NDMConfig):
        super().__init__()
        self.surface, self.bounds = surface, config.heads
        self.global_deformation = config.global_deformation
        prior = config.priors[surface]
        self.ratio_prior = {name: getattr(prior, name) for name in RATIOS if getattr(prior, name) is not None}
        if "a1_septal" in self.ratio_prior:  # bounded as a fraction of the free wall's a1 (see ``assemble``)
            self.ratio_prior["a1_septal"] /= prior.a1
        self.a0_prior = prior.a0
        self.septal_power = config.rv_septal_power if "a1_septal" in self.ratio_prior else None
        n_knots = config.resolution(surface)[0]
        self.register_buffer("u_knots", grid_uv(surface, n_knots, 3, config.u_range(surface))[0])
        self.register_buffer("basis", cosine_basis(n_knots, config.heads.n_basis))
        for name, bound in zip(("height_lower", "height_upper"), height_increment_bounds(self.u_knots)):
            self.register_buffer(name, bound.float(), persistent=False)  # constants of the knots, not weights
        self.register_buffer("prior_centre", torch.tensor(prior.centre, dtype=torch.float32))
        q = torch.tensor(prior.quaternion, dtype=torch.float32)
        self.register_buffer("prior_quaternion", q / q.norm())
        n_coeffs = self.basis.shape[1]
        sizes = {"centre": 3, "a0": 1, "quaternion": 4, "exo": n_coeffs, "eyo": n_coeffs}
        sizes.update({name: n_coeffs for name in self.ratio_prior})
        self.mlps = nn.ModuleDict({name: self._mlp(config, size) for name, size in sizes.items()})

    @staticmethod
    def _mlp(config: NDMConfig, size: int) -> nn.Sequential:
        hidden = config.heads.hidden
        mlp = nn.Sequential(nn.Linear(config.latent, hidden), nn.ReLU(), nn.Linear(hidden, size))
        nn.init.normal_(mlp[-1].weight, std=config.heads.init_std)
        nn.init.zeros_(mlp[-1].bias)
        return mlp

    def active(self, stage: str) -> list[str]:
        """Names of the heads that run (and train) at ``stage`` (none without global deformation)."""
        return [name for name in self.mlps if enabled(name, stage)] if self.global_deformation else []

    def raw_sizes(self) -> dict[str, int]:
        """Width of each head's unbounded output (what :meth:`assemble` takes)."""
        return {name: mlp[-1].out_features for name, mlp in self.mlps.items()}

    def forward(self, z: torch.Tensor, stage: str) -> PrimitiveParams:
        on = self.active(stage)
        return self.assemble({name: self.mlps[name](z) for name in on}, z)

    def assemble(self, raw: dict[str, torch.Tensor], like: torch.Tensor) -> PrimitiveParams:
        """Bound the unbounded outputs ``raw`` (name -> (B, width); the parameter functions as (B, K) basis
        coefficients) around the priors; a name missing from ``raw`` takes its prior. ``like`` (B, ...)
        gives the batch size, dtype and device. The RV's septal scale is bounded as the fraction
        ``a1_septal / a1`` around its prior fraction (negative, magnitude below 1 for every output, see
        ``NDMConfig``), then multiplied by the bounded free-wall ``a1``: the septal half bulges toward the
        free wall but always stays inside it."""
        b, n_knots, bd = like.shape[0], self.u_knots.shape[0], self.bounds
        on = set(raw)
        raw, functions = dict(raw), [name for name in raw if name in FUNCTIONS]
        if functions:  # the coefficients of all parameter functions through the basis in one product
            raw.update(zip(functions, (torch.stack([raw[n] for n in functions], 1) @ self.basis.T).unbind(1)))
        if "a3" in raw:  # the row height a0 a3(u) sin u strictly increasing in u (no fold, see ``monotone_height``)
            raw["a3"] = monotone_height(raw["a3"], self.height_lower, self.height_upper)

        def bounded(prior: float, rel: float, name: str, width: int) -> torch.Tensor:
            if name not in on:
                return like.new_full((b, width), prior)
            return prior * (1 - rel + 2 * rel * torch.sigmoid(raw[name]))

        ratios = {name: bounded(p, bd.ratio_range, name, n_knots) for name, p in self.ratio_prior.items()}
        if "a1_septal" in ratios:  # |a1_septal| < a1 at every knot: the septal half never crosses the free wall
            ratios["a1_septal"] = ratios["a1_septal"] * ratios["a1"]
        offsets = {name: bd.offset_max * torch.tanh(raw[name]) if name in on else like.new_zeros(b, n_knots)
                   for name in ("exo", "eyo")}
        centre = self.prior_centre.expand(b, 3)
        if "centre" in on:
            centre = centre + bd.centre_max * torch.tanh(raw["centre"])
        quaternion = self.prior_quaternion.expand(b, 4)
        if "quaternion" in on:
            delta = raw["quaternion"] + torch.tensor([1.0, 0.0, 0.0, 0.0], dtype=like.dtype, device=like.device)
            quaternion = quaternion_multiply(delta / delta.norm(dim=-1, keepdim=True), quaternion)
        return PrimitiveParams(
            a0=bounded(self.a0_prior, bd.a0_range, "a0", 1)[:, 0],
            a1=ratios["a1"], a2=ratios["a2"], a3=ratios["a3"], a1_septal=ratios.get("a1_septal"),
            exo=offsets["exo"], eyo=offsets["eyo"], centre=centre, quaternion=quaternion, u_knots=self.u_knots,
            septal_power=None if self.septal_power is None else like.new_full((b,), self.septal_power),
        )
