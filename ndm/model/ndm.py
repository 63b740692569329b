"""The assembled Neural Deformable Model: encoder -> per-surface heads -> primitive -> NODE flow."""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import torch
from torch import nn

from ndm.anatomy import SURFACES
from ndm.model.config import NDMConfig
from ndm.model.encoder import PointTransformerEncoder
from ndm.model.flow import NODEFlow, feature_volume, integrate_together
from ndm.model.heads import SurfaceHeads
from ndm.model.primitive import PrimitiveParams, superquadric_points
from ndm.model.stages import COMPONENT_STAGE, enabled, stage_index
from ndm.model.topology import faces, grid_uv, poles


@dataclass
class SurfaceOutput:
    """One surface of a forward pass (normalised units).

    vertices (B, V, 3) final (after the flow when enabled, else equal to global_vertices);
    global_vertices (B, V, 3) the posed primitive; faces (F, 3) long, outward, shared by the batch;
    params at the U knots; resolution (n_u, n_v) and u_range (radians) of the sampled grid.
    """

    vertices: torch.Tensor
    global_vertices: torch.Tensor
    faces: torch.Tensor
    params: PrimitiveParams
    resolution: tuple[int, int]
    u_range: tuple[float, float]


@dataclass
class NDMOutput:
    """surfaces: SURFACES name -> SurfaceOutput; z (B, latent) shape code (None when the surfaces were built
    from parameters alone, without the flow); stage it was run at."""

    surfaces: dict[str, SurfaceOutput]
    z: torch.Tensor | None
    stage: str

    def __getitem__(self, surface: str) -> SurfaceOutput:
        return self.surfaces[surface]


def _each_surface(function: Callable[[str], torch.Tensor]) -> list[torch.Tensor]:
    """``function(s)`` for each of ``SURFACES``, in order. Without gradients and with more than one torch thread, the
    three calls run side by side on Python threads (torch releases the GIL in its operations; each call in its own
    no-gradient mode, which is thread-local): a surface's flow is a chain of small operations that intra-op
    parallelism keeps busy on about one core, so three at once fill two (the forward pass's flows 0.16 -> 0.13 s on 2
    threads, docs/benchmarks.md). Each call computes what it would alone, so the results are the same."""
    if torch.is_grad_enabled() or torch.get_num_threads() < 2:
        return [function(s) for s in SURFACES]

    def without_gradients(surface: str) -> torch.Tensor:
        with torch.no_grad():
            return function(surface)

    with ThreadPoolExecutor(len(SURFACES)) as pool:
        return list(pool.map(without_gradients, SURFACES))


class NDM(nn.Module):
    """Neural Deformable Model of the LV endocardium, LV epicardium and RV (``SURFACES`` order)."""

    def __init__(self, config: NDMConfig | None = None):
        super().__init__()
        self.config = config or NDMConfig()
        self.encoder = PointTransformerEncoder(self.config)
        self.heads = nn.ModuleDict({s: SurfaceHeads(s, self.config) for s in SURFACES})
        self.flows = nn.ModuleDict({s: NODEFlow(self.config.latent, self.config.flow) for s in SURFACES})
        self.register_buffer("z_mean", torch.zeros(self.config.latent))
        self.register_buffer("z_scale", torch.ones(self.config.latent))

    def forward(
        self,
        points: torch.Tensor,
        labels: torch.Tensor,
        stage: str = "flow",
        resolution: tuple[int, int] | None = None,
        views: torch.Tensor | None = None,
    ) -> NDMOutput:
        """points (B, N, 3) normalised float, labels (B, N) long (0, 1, 2 = SURFACES), views (B, N) long
        (only with ``encoder.use_views``). ``resolution`` (n_u, n_v) applies to every surface; None
        uses the config grid of each surface. Components after ``stage`` take their prior values."""
        stage_index(stage)
        if points.ndim != 3 or points.shape[-1] != 3 or labels.shape != points.shape[:2]:
            raise ValueError(f"expected points (B, N, 3) and labels (B, N); got {tuple(points.shape)}, "
                             f"{tuple(labels.shape)}")
        if labels.numel() and (int(labels.min()) < 0 or int(labels.max()) >= len(SURFACES)):
            raise ValueError(f"labels must be 0..{len(SURFACES) - 1} ({', '.join(SURFACES)}); "
                             f"got {int(labels.min())}..{int(labels.max())}")
        return self.decode(self.encode(points, labels, views), stage, resolution, cloud=(points, labels))

    def encode(self, points: torch.Tensor, labels: torch.Tensor, views: torch.Tensor | None = None) -> torch.Tensor:
        """Shape code z (B, latent): the encoder's output, standardised by the training-cohort statistics
        that :meth:`standardise_codes` fixed (identity until then)."""
        return (self.encoder(points, labels.long(), views) - self.z_mean) / self.z_scale

    @torch.no_grad()
    def standardise_codes(self, points: torch.Tensor, labels: torch.Tensor, views: torch.Tensor | None = None) -> None:
        """Data-dependent initialisation: fix ``z_mean`` and ``z_scale`` so that the codes of these training
        clouds (B, N, 3) have zero mean and unit spread per channel (B >= 2; else nothing changes).

        The raw codes of different subjects differ by a few per cent of their size; left so, the heads
        learn the cohort's mean shape long before they learn to read the differences, and the encoder
        collapses to a constant code. Standardised (and with a slow encoder, ``encoder_lr_scale``), every
        channel carries the differences at unit scale from the first step."""
        if points.shape[0] < 2:
            return
        raw = self.encoder(points, labels.long(), views)
        self.z_mean.copy_(raw.mean(0))
        self.z_scale.copy_(raw.std(0).clamp_min(1e-6))

    def decode(self, z: torch.Tensor, stage: str, resolution: tuple[int, int] | None = None,
               cloud: tuple[torch.Tensor, torch.Tensor] | None = None) -> NDMOutput:
        """Surfaces from a shape code z (B, latent) (e.g. for test-time optimisation of z); ``cloud``: the input
        (points (B, N, 3), labels (B, N)) that a data-reading flow (``flow.data_widths``) needs."""
        stage_index(stage)
        params = {s: self.heads[s](z, stage) for s in SURFACES}
        return self.surfaces_from(params, stage, resolution, z, cloud=cloud)

    def surfaces_from(self, params: dict[str, PrimitiveParams], stage: str,
                      resolution: tuple[int, int] | None = None, z: torch.Tensor | None = None,
                      flow_steps: int | None = None, flow_method: str = "rk4",
                      cloud: tuple[torch.Tensor, torch.Tensor] | None = None,
                      volumes: dict[str, torch.Tensor] | None = None) -> NDMOutput:
        """Sample each surface's primitive at ``resolution`` (None: the config grid) and, when a shape code
        ``z`` (B, latent) is given and ``stage`` enables the flow, deform it by the surface's NODE flow
        (``flow_steps``: by that many steps of the fixed-step ``flow_method``, :meth:`NODEFlow.forward`, the three
        surfaces in one batched ODE when their grids match, ``integrate_together``; None: its solver). ``cloud``
        (points (B, N, 3), labels (B, N)): the input a data-reading flow reads, each surface its own points; or
        ``volumes``, its :meth:`feature_volumes` computed once (e.g. by a refinement that decodes many times)."""
        flow = z is not None and enabled("flow", stage)
        grids = {s: resolution or self.config.resolution(s) for s in SURFACES}
        primitive = self._primitives(params, grids)
        if flow and volumes is None:
            volumes = self.feature_volumes(cloud)
        if not flow:
            deformed = primitive
        elif flow_steps is not None and len({p.shape for p in primitive.values()}) == 1:
            # one batched ODE for the three surfaces (the same arithmetic, a third of the operations)
            stacked = integrate_together([self.flows[s] for s in SURFACES],
                                         torch.stack([primitive[s] for s in SURFACES]), z, flow_steps, flow_method,
                                         [volumes[s] for s in SURFACES] if volumes else None)
            deformed = dict(zip(SURFACES, stacked))
        else:
            volumes = volumes or {}
            deformed = dict(zip(SURFACES, _each_surface(
                lambda s: self.flows[s](primitive[s], z, flow_steps, flow_method, volumes.get(s)))))
        surfaces = {s: SurfaceOutput(deformed[s], primitive[s], self.faces(s, *grids[s]).to(primitive[s].device),
                                     params[s], grids[s], self.config.u_range(s)) for s in SURFACES}
        return NDMOutput(surfaces, z, stage)

    def feature_volumes(self, cloud: tuple[torch.Tensor, torch.Tensor] | None) -> dict[str, torch.Tensor]:
        """Each surface's ``feature_volume`` (B, C, G, G, G) of its own points of ``cloud`` (points (B, N, 3), labels
        (B, N)) when the flows read the cloud (``flow.data_widths``); else nothing. A ValueError when they do and no
        cloud is given."""
        config = self.config.flow
        if not config.data_widths:
            return {}
        if cloud is None:
            raise ValueError("this model's flow reads the input cloud (model flow.data_widths); pass its points and "
                             "labels")
        points, labels = cloud
        weights = torch.stack([(labels == index).to(points.dtype) for index in range(len(SURFACES))])  # (S, B, N)
        with torch.no_grad():  # a fixed function of the input; gradients flow through the interpolation in x
            volumes = feature_volume(points, weights, config.data_widths, config.data_grid)
        return dict(zip(SURFACES, volumes))

    def _primitives(self, params: dict[str, PrimitiveParams], grids: dict[str, tuple[int, int]]) -> dict:
        """Each surface's posed primitive (B, V, 3) on its grid; the three sampled as one batch (the same arithmetic,
        a third of the operations) when they share the grid, the knot count and the poles."""
        device = params[SURFACES[0]].a1.device
        uv = {s: tuple(t.to(device) for t in grid_uv(s, *grids[s], self.config.u_range(s))) for s in SURFACES}
        alike = (len({tuple(g) for g in grids.values()}) == 1 and len({params[s].u_knots.shape for s in SURFACES}) == 1
                 and len({poles(uv[s][0]) for s in SURFACES}) == 1)
        if not alike:
            return {s: superquadric_points(params[s], *uv[s]) for s in SURFACES}
        batch = params[SURFACES[0]].a1.shape[0]
        rows = torch.cat([uv[s][0].expand(batch, -1) for s in SURFACES])
        points = superquadric_points(PrimitiveParams.concatenate([params[s] for s in SURFACES]), rows,
                                     uv[SURFACES[0]][1])
        return dict(zip(SURFACES, points.split(batch)))

    def faces(self, surface: str, n_u: int, n_v: int) -> torch.Tensor:
        """(F, 3) outward triangles of ``surface`` at (n_u, n_v)."""
        return faces(surface, n_u, n_v, self.config.u_range(surface))

    def trainable_parameters(self, stage: str) -> list[nn.Parameter]:
        """Parameters that receive gradients at ``stage``: the encoder, every head enabled at or before
        ``stage`` (earlier components keep training) and, at "flow", the flows."""
        params = list(self.encoder.parameters())
        for s in SURFACES:
            for name in self.heads[s].active(stage):
                params += list(self.heads[s].mlps[name].parameters())
        if enabled("flow", stage):
            params += list(self.flows.parameters())
        return params

    def introduced_parameters(self, stage: str) -> list[nn.Parameter]:
        """The part of :meth:`trainable_parameters` that ``stage`` itself adds: the heads it enables and,
        at "flow", the flows (the encoder and earlier heads are not included)."""
        params = []
        for s in SURFACES:
            for name in self.heads[s].active(stage):
                if COMPONENT_STAGE[name] == stage:
                    params += list(self.heads[s].mlps[name].parameters())
        if stage == "flow":
            params += list(self.flows.parameters())
        return params

    @staticmethod
    def parameter_table(output: NDMOutput, surface: str) -> dict[str, torch.Tensor]:
        """Parameter functions of ``surface`` at its knots (normalised units, detached): "u" (U,) radians
        and "a0" (broadcast), "a1", "a2", "a3", "exo", "eyo" (B, U); RV adds "a1_septal" (B, U)
        ("a1" is then the free wall) and "septal_power" (broadcast, when the primitive has one)."""
        p = output[surface].params.detach()
        table = {"u": p.u_knots, "a0": p.a0[:, None].expand_as(p.a1), "a1": p.a1, "a2": p.a2, "a3": p.a3,
                 "exo": p.exo, "eyo": p.eyo}
        if p.a1_septal is not None:
            table["a1_septal"] = p.a1_septal
        if p.septal_power is not None:
            table["septal_power"] = p.septal_power[:, None].expand_as(p.a1)
        return table
