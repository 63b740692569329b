"""Batches for training and inference: fixed-size clouds and per-surface targets, as tensors."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from ndm.anatomy import SURFACES
from ndm.geometry.spatial import point_normals
from ndm.prepare.model_inputs import ModelInputs, load_model_inputs


@dataclass
class Batch:
    """A batch of B subjects in the model frame.

    Attributes:
        points: ``(B, N, 3)`` float32 input clouds.
        labels: ``(B, N)`` int64 surface index of each point.
        views: ``(B, N)`` int64 view index of each point.
        targets: surface -> ``(B, M, 3)`` supervision points.
        scale_per_mm: ``(B,)`` model units per millimetre of each subject.
        target_normals: surface -> ``(B, M, 3)`` unit normals of the targets (empty unless asked for).
    """

    points: torch.Tensor
    labels: torch.Tensor
    views: torch.Tensor
    targets: dict[str, torch.Tensor]
    scale_per_mm: torch.Tensor
    target_normals: dict[str, torch.Tensor] = field(default_factory=dict)

    def to(self, device: torch.device | str) -> "Batch":
        return Batch(self.points.to(device), self.labels.to(device), self.views.to(device),
                     {k: v.to(device) for k, v in self.targets.items()}, self.scale_per_mm.to(device),
                     {k: v.to(device) for k, v in self.target_normals.items()})


def resample_indices(n_available: int, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` indices into ``n_available`` items: a random subset, or all of them plus random repeats."""
    if n_available >= n:
        return np.sort(rng.choice(n_available, n, replace=False))
    return np.concatenate([np.arange(n_available), rng.choice(n_available, n - n_available, replace=True)])


def sparse_targets(inputs: ModelInputs, n: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """Per-surface supervision from the input cloud itself (``sparse`` supervision): ``(n, 3)`` each."""
    out = {}
    for index, surface in enumerate(SURFACES):
        points = inputs.points[inputs.surface == index]
        out[surface] = points[resample_indices(len(points), n, rng)]
    return out


#: Neighbours of each target point whose spread gives its normal (``point_normals``).
NORMAL_NEIGHBOURS = 12


def make_batch(samples: list[ModelInputs], n_points: int, supervision: str, n_targets: int,
               rng: np.random.Generator, normals: bool = False) -> Batch:
    """Stack subjects into a :class:`Batch`; clouds are resampled to ``n_points``, targets to ``n_targets``.

    With ``normals`` (dense supervision only), each target also gets the normal of the surface there, estimated
    from all of the subject's targets of that surface (``point_normals`` of ``NORMAL_NEIGHBOURS``) before they are
    resampled: ``Batch.target_normals``."""
    if normals and supervision == "sparse":
        raise ValueError("target normals need dense supervision (a contour's points do not give a surface normal)")
    points, labels, views = [], [], []
    targets, target_normals = {s: [] for s in SURFACES}, {s: [] for s in SURFACES}
    for sample in samples:
        idx = resample_indices(len(sample.points), n_points, rng)
        points.append(sample.points[idx])
        labels.append(sample.surface[idx])
        views.append(sample.view[idx])
        if supervision == "dense":
            if not sample.targets:
                raise ValueError("dense supervision needs ground-truth samples in the model inputs")
            chosen = {}
            for surface in SURFACES:
                pool = sample.targets[surface]
                index = resample_indices(len(pool), n_targets, rng)
                chosen[surface] = pool[index]
                if normals:
                    target_normals[surface].append(point_normals(pool, NORMAL_NEIGHBOURS)[index])
        elif supervision == "sparse":
            chosen = sparse_targets(sample, n_targets, rng)
        else:
            raise ValueError(f"supervision must be 'dense' or 'sparse', not {supervision!r}")
        for surface in SURFACES:
            targets[surface].append(chosen[surface])
    return Batch(
        points=torch.from_numpy(np.stack(points)).float(),
        labels=torch.from_numpy(np.stack(labels)).long(),
        views=torch.from_numpy(np.stack(views)).long(),
        targets={s: torch.from_numpy(np.stack(v)).float() for s, v in targets.items()},
        scale_per_mm=torch.tensor([s.scale_per_mm for s in samples], dtype=torch.float32),
        target_normals={s: torch.from_numpy(np.stack(v)).float() for s, v in target_normals.items() if v},
    )


def load_all(paths: list[str | Path]) -> list[ModelInputs]:
    """Load every subject's model inputs once (they are small)."""
    return [load_model_inputs(p) for p in paths]
