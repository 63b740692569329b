"""A smooth invertible deformation of space: a Gaussian-kernel velocity field integrated in injective steps.

The velocity at a point x (normalised units) is a sum of Gaussian bumps on K fixed centres c_k,

    v(x) = sum_k exp(-|x - c_k|^2 / (2 sigma^2)) w_k,

stationary in time, and the deformation is its flow over unit time, integrated with n explicit Euler steps
x <- x + v(x) / n. Each step is a diffeomorphism of space when v / n has Lipschitz constant below 1: then
x + v(x) / n = y + v(y) / n forces |x - y| <= Lip(v) / n |x - y|, so x = y, and I + grad v / n is invertible
everywhere. The gradient of one bump has norm at most exp(-1/2) / sigma (at |x - c_k| = sigma), so

    Lip(v) <= exp(-1/2) / sigma * sum_k |w_k|,

and :meth:`KernelFlow.n_steps` takes enough steps to keep Lip(v) / n <= ``STEP_LIPSCHITZ`` < 1. The composition
is then a diffeomorphism too: the continuum surface it moves cannot fold or cross itself, and every vertex keeps
its index (correspondence). The flat triangles between moved vertices follow the continuum only up to the
field's curvature over one triangle; ``ndm.refine`` checks the meshes it writes.

The squared norm of the field in the kernel's reproducing-kernel Hilbert space, sum_jk G_jk w_j . w_k with
G_jk = exp(-|c_j - c_k|^2 / (2 sigma^2)), is the smoothness penalty of coherent point drift and of LDDMM.

Where a moved mesh must not change, :meth:`KernelFlow.quietened` zeroes the weights of the centres near it: the
result is again a kernel flow (no larger bound, no extra steps), whose velocity there is only what farther centres
contribute (a factor exp(-2) = 0.14 at two widths).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from ndm.geometry.sampling import farthest_point_indices

STEP_LIPSCHITZ = 0.9
"""Largest Lipschitz constant of one Euler step's displacement v / n (below 1: each step is injective)."""

GAUSSIAN_GRADIENT_MAX = math.exp(-0.5)
"""max over x of |grad exp(-|x|^2 / (2 sigma^2))| times sigma."""


def farthest_point_centres(points: torch.Tensor, count: int) -> torch.Tensor:
    """(min(count, N), 3) centres: a farthest-point subset of ``points`` (N, 3), starting at point 0
    (deterministic), detached."""
    points = points.detach()
    index = farthest_point_indices(points.cpu().numpy(), count).astype(np.int64)
    return points[torch.from_numpy(index).to(points.device)].clone()


@dataclass
class KernelFlow:
    """A Gaussian-kernel velocity field: ``centres`` (K, 3) fixed, ``weights`` (K, 3) the velocity coefficients
    (normalised units per unit time), ``width`` sigma (normalised units).

    A stack of S fields of one width is one KernelFlow with ``centres`` and ``weights`` (S, K, 3): it moves points
    (S, N, 3), field s on points s (each operation once for the stack); :meth:`unstacked` gives the S fields."""

    centres: torch.Tensor
    weights: torch.Tensor
    width: float

    @classmethod
    def zero(cls, centres: torch.Tensor, width: float) -> "KernelFlow":
        """The identity deformation on ``centres`` (K, 3), with weights that require gradients."""
        if width <= 0:
            raise ValueError(f"kernel flow width must be positive, got {width}")
        return cls(centres, torch.zeros_like(centres, requires_grad=True), width)

    def kernel(self, points: torch.Tensor) -> torch.Tensor:
        """(..., N, K) Gaussian kernel between ``points`` (..., N, 3) and the centres (..., K, 3)."""
        squared = (points.square().sum(-1, keepdim=True) + self.centres.square().sum(-1)[..., None, :]
                   - 2 * points @ self.centres.transpose(-1, -2)).clamp_min(0.0)  # one product: a cheap backward
        return torch.exp(-squared / (2 * self.width**2))

    def velocity(self, points: torch.Tensor) -> torch.Tensor:
        """(..., N, 3) velocity at ``points`` (..., N, 3)."""
        return self.kernel(points) @ self.weights

    def lipschitz_bound(self) -> float:
        """An upper bound of the velocity's Lipschitz constant over all of space (per unit time); of a stack, the
        largest of its fields' bounds."""
        return GAUSSIAN_GRADIENT_MAX / self.width * float(self.weights.detach().norm(dim=-1).sum(-1).max())

    def unstacked(self) -> list["KernelFlow"]:
        """The S fields of a stack (``centres`` (S, K, 3)), each detached."""
        return [KernelFlow(c, w, self.width) for c, w in zip(self.centres, self.weights.detach())]

    def n_steps(self) -> int:
        """Euler steps that keep each step injective: at least 1, and Lip(v) / n <= STEP_LIPSCHITZ."""
        return max(1, math.ceil(self.lipschitz_bound() / STEP_LIPSCHITZ))

    def energy(self) -> torch.Tensor:
        """Scalar squared RKHS norm sum_jk G_jk w_j . w_k of the velocity (the smoothness penalty; of a stack, the
        sum over its fields)."""
        return (self.weights * (self.kernel(self.centres) @ self.weights)).sum()

    def quietened(self, points: torch.Tensor, radius: float) -> "KernelFlow":
        """The same field (one, not a stack), detached, with the weights of every centre within ``radius`` of any of
        ``points`` (Q, 3) set to zero."""
        near = (torch.cdist(self.centres, points.detach()) < radius).any(1, keepdim=True)
        return KernelFlow(self.centres, torch.where(near, 0.0, self.weights.detach()), self.width)

    def __call__(self, points: torch.Tensor, steps: int | None = None) -> torch.Tensor:
        """``points`` (..., N, 3) moved by the flow over unit time: (..., N, 3), differentiable in the weights.
        ``steps`` Euler steps (None: :meth:`n_steps`, the count that makes the map provably injective)."""
        steps = self.n_steps() if steps is None else steps
        for _ in range(steps):
            points = points + self.velocity(points) / steps
        return points
