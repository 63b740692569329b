"""Test-time refinement: the network's prediction fitted further to one input cloud.

The forward pass gives the shape code z and, per surface, the heads' unbounded outputs (the global
parameters: centre, scale, rotation, a1-a3(u), offsets(u)). Refinement frees both, starts them at the
prediction, and runs Adam on

    sum over surfaces s of  mean_{p in P_s} d(p, S_s)  +  coverage * mean_v min_{p in P_s} |v - p|
    + anchor * (mean (raw - raw_0)^2 + mean (z - z_0)^2)  +  roughness * sum over s of L_r(s)

with P_s the input points of label s, S_s the surface's triangle mesh at the refinement grid and v its vertices
(normalised units). d is the exact point-to-triangle distance (``ndm.geometry.differentiable``; the nearest
vertex, used before, overstates it by up to half a grid cell and pulls vertices onto the points), so the first
term is the data fidelity that is measured. The closest-triangle candidates of each point are searched again every
``CANDIDATE_EVERY`` steps. The second term, small, keeps each surface close to its contours where the planes cut
it; the anchor keeps the result near the prediction. L_r is the curvature of the surface's parameter functions along
u (``ndm.model.losses.roughness_loss``): fitted to slices alone, free functions bulge between the slice levels.

With ``section`` > 0 both phases add ``section`` times, per surface, the mean distance from the mesh's outline in
every slice plane with a closed contour of that surface to the contour's polyline, beyond ``SECTION_TOLERANCE``
sampling steps (``ndm.geometry.sections``): where the outline runs on past the drawn contour (the RV's horn tips, an
apical slice the surface overhangs) the first term sees nothing. Open contours (long-axis ones ending at the valves)
are left out: the drawing may stop anywhere along the surface. The planes are fitted to each slice's points.

With ``slice_shifts`` the refinement also estimates one in-plane shift t_k = (t_u, t_v) per slice k (breath-hold
misalignment between clinical slices): every point p of slice k enters the distances as p + t_u a_u + t_v a_v
(a_u, a_v the slice's in-plane axes), and ``shift_weight * mean_k |t_k|^2`` keeps the shifts small.
Parameters stay inside the heads' bounds (``SurfaceHeads.assemble``) and the NODE flow stays a
diffeomorphism, so refined surfaces keep the model's topology and correspondence. While iterating, the flow may be
integrated by a few fixed steps (``flow_steps`` of ``flow_method``: one midpoint step for the workflow, within
0.001 mm of the model's own solver on the shipped model); what is written is decoded with the model's solver.

Refinement is dispatch-bound (800-vertex meshes, a few thousand small tensor operations a step), so each step is
written to issue few of them: the model's weights are held fixed (no gradient recorded for them), the three
surfaces' data terms are evaluated on one concatenated mesh (``data_terms``) and their NODE flows as one batched ODE.

With ``field_steps`` a second phase registers each surface to its points with a per-subject deformation of space
(``ndm.geometry.kernel_flow``): a Gaussian-kernel velocity field on ``field_centres`` farthest-point vertices of the
surface, of width ``field_width``, integrated over unit time after the model's own flow. Adam fits its weights W to

    mean_{p in P_s} d(p, phi(S_s))  +  coverage * mean_v min_p |phi(v) - p|  +  field_smoothness * ||v||_H^2

(||v||_H^2 = sum_jk G_jk w_j . w_k, coherent point drift's smoothness term), integrating with ``FIT_STEPS`` Euler
steps while fitting; the surfaces it starts from are decoded with the model's solver, and the three fields are
fitted as one stack (``KernelFlow`` with a leading surface axis). The surfaces written are moved with the step count
that makes the map provably injective (``KernelFlow.n_steps``), so the refined surface is the model's surface under
a diffeomorphism, vertex for vertex. Flat triangles can still cross where two sheets of a surface nearly touch (the
RV's horns, an apex fan, a basal rim the code phase left crossing already). The moved mesh first passes the fold guard
(``ndm.model.fold_guard.unfold_surface``, which refills a folded patch a few rings wide from its border); only where
it still self-intersects do the centres within ``QUIET_RADIUS`` widths of the crossing triangles lose their weights
(``KernelFlow.quietened``) and the flow is applied again, the radius growing each time, at most ``FIELD_BACKOFF``
times; a flow whose mesh still crosses itself is dropped (the surface keeps the model's shape). Judging the flow
before the guard silenced fields over 10 mm or more for folds of a few faces, or dropped them for crossings the
code phase had left, and which branch was taken depended on float rounding (the thread count).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, fields, replace
from itertools import accumulate

import torch

from ndm.anatomy import SURFACES
from ndm.checks import reject_unknown_keys
from ndm.geometry.alignment import check_alignment
from ndm.geometry.differentiable import nearest_faces, point_to_mesh
from ndm.geometry.intersection import crossing_faces
from ndm.geometry.kernel_flow import KernelFlow, farthest_point_centres
from ndm.geometry.sections import contour_segments, contour_spacing, fit_planes, mesh_edges, section_excess
from ndm.model import NDM, NDMOutput, roughness_loss
from ndm.model.flow import fixed_step_method
from ndm.model.fold_guard import unfold_surface
from ndm.model.stages import enabled


CANDIDATE_EVERY = 10
"""Refinement steps between two searches of each target point's closest-triangle candidates."""

FIT_STEPS = 4
"""Euler steps of the kernel flow while its weights are fitted (the result is moved with the certified count)."""

FIELD_BACKOFF = 4
"""How many times a kernel flow whose mesh self-intersects is quietened again before it is dropped."""

SECTION_TOLERANCE = 0.1
"""The outline's distance to its slice's contour, in the contour's sampling steps, below which the section term does
not pull (``ndm.geometry.sections.section_excess``)."""

QUIET_RADIUS = 1.0
"""Radius, in kernel widths, around the crossing triangles within which the first try zeroes the centres' weights
(each further try adds one width)."""


@dataclass(frozen=True)
class RefineSettings:
    """Adam steps (0 = no refinement), learning rate (cosine-annealed to ``lr_end`` over the steps; None: constant),
    the (n_u, n_v) grid and the flow's steps while refining (``flow_steps`` of the fixed-step ``flow_method``, one of
    ``ndm.model.flow.FIXED_STEP_METHODS``; None: the model's own solver; the result is always decoded with the
    model's solver), the weights of the
    surface-to-points term (``coverage``), of the pull towards the prediction (``anchor``) and of the parameter
    functions' curvature (``roughness``, L_r of ``ndm.model.losses.roughness_loss``); whether to
    estimate per-slice in-plane shifts and the weight of their penalty (normalised units).

    The kernel-flow registration (second phase, 0 ``field_steps`` = off): its Adam steps and rate, the Gaussian
    width sigma (normalised units; about 54 mm per unit for a heart of 100 mm), the number of centres per surface
    and the weight of the field's squared RKHS norm.

    ``section`` > 0 adds, in both phases, that weight times the mean distance, beyond ``SECTION_TOLERANCE`` sampling
    steps, from each surface's outline in every slice plane with a closed contour of it to that contour's polyline
    (``section_terms``, ``ndm.geometry.sections``): the outline that runs on past a contour, which the points'
    distance cannot see.

    ``passes`` > 1 (only without refinement steps): that many forward passes, each on another seeded draw of the
    encoder's input points, averaged vertex by vertex (``ndm.model.ensemble``).

    ``align`` (one of ``ndm.geometry.alignment.ALIGNMENTS``): the global map, shared by the three surfaces, that
    the result is finally aligned to the input points by (``align_to_points``; "none" = as predicted)."""

    steps: int = 0
    lr: float = 0.05
    lr_end: float | None = None
    resolution: tuple[int, int] = (20, 40)
    flow_steps: int | None = None
    flow_method: str = "rk4"
    coverage: float = 0.1
    anchor: float = 0.0
    roughness: float = 0.0
    slice_shifts: bool = False
    shift_weight: float = 10.0
    field_steps: int = 0
    field_lr: float = 0.01
    field_width: float = 0.15
    field_centres: int = 150
    field_smoothness: float = 1.0e-3
    section: float = 0.0
    passes: int = 1
    align: str = "affine"

    def __post_init__(self) -> None:
        fixed_step_method(self.flow_method)
        check_alignment(self.align)
        if self.passes < 1:
            raise ValueError(f"refinement.passes must be at least 1, got {self.passes}")
        if self.passes > 1 and (self.steps > 0 or self.field_steps > 0):
            raise ValueError("refinement.passes > 1 averages forward passes and refinement starts from one: "
                             "set steps and field_steps to 0, or passes to 1")

    @classmethod
    def recommended(cls) -> "RefineSettings":
        """The two-phase refinement of the workflow's ``ndm_refined`` (config.yaml, where the measurements are;
        ``ndm reconstruct --refine``): 100 z/heads steps with roughness (the flow by one midpoint step meanwhile),
        then 60 kernel-flow steps, the section term on in both; no final alignment (the refinement fits the pose
        itself: aligning after it changed the validation CD by 0.000 / -0.009 mm)."""
        # the other fields at their defaults
        return cls(steps=100, flow_steps=1, flow_method="midpoint", roughness=3.0e-4, field_steps=60, section=1.0,
                   align="none")

    @classmethod
    def from_dict(cls, values: dict | None) -> "RefineSettings":
        values = dict(values or {})
        reject_unknown_keys(values, cls.__dataclass_fields__, "refinement")
        if "resolution" in values:
            values["resolution"] = tuple(int(n) for n in values["resolution"])
        for name in (f.name for f in fields(cls) if f.type == "float"):
            if name in values:  # YAML reads 3e-4 (no dot) as a string: a clear error, not a crash mid-refinement
                try:
                    values[name] = float(values[name])
                except (TypeError, ValueError):
                    raise ValueError(f"refinement.{name} must be a number, not {values[name]!r}") from None
        return cls(**values)


@dataclass(frozen=True)
class SliceGeometry:
    """The slices of the refined targets, in the model frame.

    plane_of: surface -> (M_s,) long, the slice index of each target point (targets' order);
    axes: (P, 2, 3) the in-plane unit axes (a_u, a_v) of each slice (zero rows: a slice that cannot move);
    names: the P slice names.
    """

    plane_of: dict[str, torch.Tensor]
    axes: torch.Tensor
    names: list[str]


@dataclass
class Refined:
    """The refined output and, with slice shifts, the (P, 2) shifts (t_u, t_v) in normalised units."""

    output: NDMOutput
    shifts: torch.Tensor | None = None


def data_terms(vertices: Sequence[torch.Tensor], faces: Sequence[torch.Tensor], targets: Sequence[torch.Tensor],
               candidates: Sequence[torch.Tensor], coverage: float) -> torch.Tensor:
    """(S,) the data term of each of S surfaces: the mean exact distance of its target points ``targets[s]``
    (M_s, 3) to its mesh (``vertices[s]`` (V_s, 3), ``faces[s]`` (F_s, 3), closest triangle among ``candidates[s]``
    (M_s, k)), plus ``coverage`` times the mean distance of each of its vertices to its nearest target point.

    The S meshes and clouds are concatenated (indices offset), so each operation runs once for all surfaces. The
    nearest target points are found without gradient and only those distances recomputed: the value and gradient of
    ``cdist(v, t).amin(1).mean()``, without cdist's backward through all V x M pairs."""
    vertex_counts, target_counts = [len(v) for v in vertices], [len(t) for t in targets]
    mesh, points = torch.cat(list(vertices)), torch.cat(list(targets))
    all_faces = torch.cat([f + o for f, o in zip(faces, _starts(vertex_counts))])
    all_candidates = torch.cat([c + o for c, o in zip(candidates, _starts([len(f) for f in faces]))])
    terms = _segment_means(point_to_mesh(points, mesh, all_faces, all_candidates), target_counts)
    if coverage <= 0:
        return terms
    with torch.no_grad():
        nearest = torch.cat([torch.cdist(v, t).argmin(1) + o
                             for v, t, o in zip(vertices, targets, _starts(target_counts))])
    return terms + coverage * _segment_means((mesh - points[nearest]).norm(dim=1), vertex_counts)


def _starts(counts: list[int]) -> list[int]:
    """Where each of consecutive blocks of ``counts`` rows starts."""
    return [0, *accumulate(counts[:-1])]


def _segment_means(values: torch.Tensor, counts: list[int]) -> torch.Tensor:
    """(S,) means of the consecutive blocks of ``counts`` entries of ``values`` (sum(counts),)."""
    sizes = torch.tensor(counts, device=values.device)
    segment = torch.repeat_interleave(torch.arange(len(counts), device=values.device), sizes)
    return values.new_zeros(len(counts)).index_add(0, segment, values) / sizes


def refine_prediction(model: NDM, points: torch.Tensor, labels: torch.Tensor, stage: str,
                      settings: RefineSettings, views: torch.Tensor | None = None,
                      targets: dict[str, torch.Tensor] | None = None,
                      resolution: tuple[int, int] | None = None, slices: SliceGeometry | None = None) -> Refined:
    """Predict from ``points`` (1, N, 3) / ``labels`` (1, N) (normalised), refine, and decode at ``resolution``
    (None: the model's grid). Without refinement steps a batch (B, N, 3) of B draws is decoded as B outputs.

    ``targets`` (surface -> (1, M, 3)) are the points the refinement fits; default: the input points of each
    label. ``slices`` (needed for ``settings.slice_shifts``) places each target point on its slice. With
    ``settings.steps == 0`` and ``settings.field_steps == 0`` this is the plain forward pass. The model's weights
    are held fixed meanwhile (no gradient is recorded or computed for them).
    """
    with _frozen(model):
        return _refine(model, points, labels, stage, settings, views, targets, resolution, slices)


@contextmanager
def _frozen(model: NDM) -> Iterator[None]:
    """Within: no parameter of ``model`` requires a gradient; after: each as it was."""
    flags = [p.requires_grad for p in model.parameters()]
    model.requires_grad_(False)
    try:
        yield
    finally:
        for parameter, flag in zip(model.parameters(), flags):
            parameter.requires_grad_(flag)


def _refine(model: NDM, points: torch.Tensor, labels: torch.Tensor, stage: str, settings: RefineSettings,
            views: torch.Tensor | None, targets: dict[str, torch.Tensor] | None,
            resolution: tuple[int, int] | None, slices: SliceGeometry | None) -> Refined:
    with torch.no_grad():
        z0 = model.encode(points, labels, views)
        raw0 = {s: {name: model.heads[s].mlps[name](z0) for name in model.heads[s].active(stage)} for s in SURFACES}
    if settings.steps <= 0 and settings.field_steps <= 0:
        with torch.no_grad():
            return Refined(model.decode(z0, stage, resolution, cloud=(points, labels)))
    if targets is None:
        targets = {s: points[labels == i][None] for i, s in enumerate(SURFACES)}
    if (settings.slice_shifts or settings.section > 0) and slices is None:
        raise ValueError("slice_shifts and section need the slices of the targets (the cloud's planes)")
    z = z0.clone().requires_grad_(True)
    raw = {s: {name: t.clone().requires_grad_(True) for name, t in heads.items()} for s, heads in raw0.items()}
    shifts = None
    if settings.slice_shifts:
        shifts = torch.zeros(len(slices.names), 2, dtype=points.dtype, requires_grad=True)

    def moved(s: str) -> torch.Tensor:
        if shifts is None:
            return targets[s]
        index = slices.plane_of[s]
        return targets[s] + (shifts[index, :, None] * slices.axes[index]).sum(1)[None]

    def surfaces(grid: tuple[int, int] | None, flow_steps: int | None = None, flow_method: str = "rk4") -> NDMOutput:
        params = {s: model.heads[s].assemble(raw[s], z) for s in SURFACES}
        return model.surfaces_from(params, stage, grid, z, flow_steps, flow_method, volumes=volumes)

    volumes = model.feature_volumes((points, labels)) if enabled("flow", stage) else None  # once for every step
    fitted = [s for s in SURFACES if targets[s].shape[1] > 0]
    section_term = section_terms(settings.section, {s: targets[s][0] for s in fitted}, slices, moved)
    if settings.steps > 0:
        free = [z] + [t for heads in raw.values() for t in heads.values()] + ([] if shifts is None else [shifts])
        optimiser = torch.optim.Adam(free, lr=settings.lr, foreach=True)  # one op for all tensors
        schedule = None if settings.lr_end is None else torch.optim.lr_scheduler.CosineAnnealingLR(
            optimiser, settings.steps, eta_min=settings.lr_end)
        candidates: list[torch.Tensor] = []
        with torch.enable_grad():
            for step in range(settings.steps):
                output = surfaces(settings.resolution, settings.flow_steps, settings.flow_method)
                meshes, clouds = [output[s] for s in fitted], [moved(s)[0] for s in fitted]
                if step % CANDIDATE_EVERY == 0:
                    candidates = [nearest_faces(c, m.vertices[0], m.faces) for c, m in zip(clouds, meshes)]
                loss = data_terms([m.vertices[0] for m in meshes], [m.faces for m in meshes], clouds, candidates,
                                  settings.coverage).sum()
                if section_term is not None:
                    loss = loss + section_term({s: output[s].vertices[0] for s in fitted},
                                               {s: output[s].faces for s in fitted})
                if shifts is not None:
                    loss = loss + settings.shift_weight * shifts.square().sum(1).mean()
                if settings.roughness > 0:
                    loss = loss + settings.roughness * sum(roughness_loss(output[s].params).sum() for s in SURFACES)
                if settings.anchor > 0:
                    drift = [(raw[s][n] - raw0[s][n]).square().mean() for s in SURFACES for n in raw[s]]
                    loss = loss + settings.anchor * (sum(drift) + (z - z0).square().mean())
                optimiser.zero_grad()
                loss.backward()
                optimiser.step()
                if schedule is not None:
                    schedule.step()
    with torch.no_grad():
        output = surfaces(resolution)
    if settings.field_steps > 0:
        with torch.no_grad():  # the model's own solver: the flows are fitted to the surfaces they will move
            base = surfaces(settings.resolution)
        flows = fit_kernel_flows(base, {s: lambda s=s: moved(s) for s in fitted}, settings, shifts, section_term)
        output = deformed(output, flows)
    return Refined(output, None if shifts is None else shifts.detach().clone())


def section_terms(weight: float, targets: dict[str, torch.Tensor], slices: SliceGeometry | None,
                  moved: Callable[[str], torch.Tensor]) -> Callable | None:
    """The section term of the refinement, or None for ``weight`` 0: a function of the surfaces' vertices and faces
    (surface -> (V, 3) / (F, 3)) giving ``weight`` times the sum over surfaces of ``section_excess`` against the
    closed contours through that surface's target points (``targets``: surface -> (M_s, 3), in the slices'
    drawing order; ``moved(s)`` (1, M_s, 3) the same points under the current slice shifts). The planes are fitted to
    all targets of a slice; contours, sampling steps and tolerances are worked out once."""
    if weight <= 0:
        return None
    names = list(targets)
    normals, offsets, usable = fit_planes(torch.cat([targets[s] for s in names]),
                                          torch.cat([slices.plane_of[s] for s in names]), len(slices.names))
    spacing = {s: contour_spacing(targets[s], slices.plane_of[s], len(slices.names)) for s in names}
    contours = {s: contour_segments(targets[s], slices.plane_of[s], spacing[s]) for s in names}
    tolerance = {s: torch.where(usable & contours[s].closed, SECTION_TOLERANCE * spacing[s], float("inf"))
                 for s in names}
    edges: dict[tuple[str, int], torch.Tensor] = {}  # per surface and grid (face count): both phases share one

    def term(vertices: dict[str, torch.Tensor], faces: dict[str, torch.Tensor]) -> torch.Tensor:
        for s in vertices:
            if (s, len(faces[s])) not in edges:
                edges[s, len(faces[s])] = mesh_edges(faces[s])
        return weight * sum(section_excess(v, edges[s, len(faces[s])], moved(s)[0], contours[s], normals, offsets,
                                           tolerance[s]) for s, v in vertices.items())

    return term


def fit_kernel_flows(base: NDMOutput, targets: dict, settings: RefineSettings, shifts: torch.Tensor | None,
                     section_term: Callable | None = None) -> dict[str, KernelFlow]:
    """One kernel flow per surface of ``targets`` (surface -> a callable giving its (1, M, 3) points, moved by the
    current ``shifts``), fitted to move ``base``'s fixed mesh (the refinement grid) onto them; ``shifts`` (P, 2),
    when given, are fitted along (with their penalty); ``section_term`` (moved vertices and faces, surface ->
    (V, 3) / (F, 3), to a weighted loss), when given, is added. Surfaces with as many vertices (all of them on one grid)
    are fitted as one stack of flows, each operation once for the stack."""
    names = list(targets)
    groups: dict[int, list[str]] = {}
    for s in names:
        groups.setdefault(base[s].vertices.shape[1], []).append(s)
    stacks = [(group, torch.stack([base[s].vertices[0] for s in group]),
               KernelFlow.zero(torch.stack([farthest_point_centres(base[s].vertices[0], settings.field_centres)
                                            for s in group]), settings.field_width))
              for group in groups.values()]
    free = [flow.weights for _, _, flow in stacks] + ([] if shifts is None else [shifts])
    optimiser = torch.optim.Adam(free, lr=settings.field_lr, foreach=True)
    faces = [base[s].faces for s in names]
    candidates: list[torch.Tensor] = []
    with torch.enable_grad():
        for step in range(settings.field_steps):
            moved = {s: v for group, start, flow in stacks for s, v in zip(group, flow(start, FIT_STEPS))}
            vertices, points = [moved[s] for s in names], [targets[s]()[0] for s in names]
            if step % CANDIDATE_EVERY == 0:
                candidates = [nearest_faces(p, v.detach(), f) for p, v, f in zip(points, vertices, faces)]
            loss = (data_terms(vertices, faces, points, candidates, settings.coverage).sum()
                    + settings.field_smoothness * sum(flow.energy() for _, _, flow in stacks))
            if shifts is not None:
                loss = loss + settings.shift_weight * shifts.square().sum(1).mean()
            if section_term is not None:
                loss = loss + section_term(moved, {s: base[s].faces for s in names})
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
    return {s: single for group, _, flow in stacks for s, single in zip(group, flow.unstacked())}


def deformed(output: NDMOutput, flows: dict[str, KernelFlow]) -> NDMOutput:
    """``output`` with each surface of ``flows`` moved by its flow (certified step count, subject 0), no gradient,
    and its folds repaired by the fold guard. Where the guarded mesh still self-intersects, the centres near the
    crossing triangles are silenced and the flow is applied again (``FIELD_BACKOFF`` times, growing radius); a flow
    whose mesh the guard cannot clear is dropped."""
    surfaces = dict(output.surfaces)
    with torch.no_grad():
        for s, flow in flows.items():
            start, faces = output[s].vertices[0], output[s].faces
            crossed = start[:0]
            for attempt in range(FIELD_BACKOFF + 1):
                moved = unfold_surface(s, replace(output[s], vertices=flow(start)[None]), report=False)
                crossing = crossing_faces(moved.vertices[0].cpu().numpy(), faces.cpu().numpy())
                if not crossing.any():
                    surfaces[s] = moved
                    break
                crossed = torch.cat([crossed, start[faces[torch.from_numpy(crossing)]].mean(1)])
                flow = flow.quietened(crossed, (QUIET_RADIUS + attempt) * flow.width)
    return replace(output, surfaces=surfaces)
