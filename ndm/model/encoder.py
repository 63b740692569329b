"""Point-transformer encoder (Zhao et al. 2021) of a sparse labelled cloud into a shape code z.

Per point input: xyz (normalised units) + one-hot surface label (3) [+ one-hot view (2)]. Levels:
an input MLP and one transformer block at full resolution (channels[0]); then per further channel
entry a transition-down block (deterministic farthest point sampling by ``stride`` + kNN max
pooling) and a transformer block. Global average pooling and a linear layer give z (B, latent).
Vector attention over kNN neighbourhoods (k) with a learned relative position encoding.
"""

from __future__ import annotations

import fpsample
import numpy as np
import torch
from torch import nn

from ndm.anatomy import SURFACES, VIEWS
from ndm.model.config import NDMConfig


def knn(query: torch.Tensor, ref: torch.Tensor, k: int) -> torch.Tensor:
    """Indices (B, M, k) of the k nearest ``ref`` (B, N, 3) points of each ``query`` (B, M, 3)."""
    return torch.cdist(query, ref).topk(min(k, ref.shape[1]), dim=-1, largest=False).indices


def gather(x: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
    """Rows of x (B, N, C) at idx (B, M, k) -> (B, M, k, C)."""
    b, m, k = idx.shape
    flat = idx.reshape(b, m * k, 1).expand(-1, -1, x.shape[-1])
    return x.gather(1, flat).reshape(b, m, k, x.shape[-1])


def farthest_point_sampling(xyz: torch.Tensor, m: int) -> torch.Tensor:
    """Indices (B, m) of a deterministic farthest point sample of xyz (B, N, 3), seeded by the point
    farthest from the centroid (independent of the input order up to ties). Computed by ``fpsample``'s
    exact FPS (C++) on the CPU; the indices carry no gradient."""
    points = xyz.detach().to("cpu", torch.float32).numpy()
    seeds = np.square(points - points.mean(1, keepdims=True)).sum(-1).argmax(1)
    chosen = [fpsample.fps_sampling(p, m, start_idx=int(s)).astype(np.int64) for p, s in zip(points, seeds)]
    return torch.from_numpy(np.stack(chosen)).to(xyz.device)


def _mlp(c_in: int, c_out: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(c_in, c_out), nn.LayerNorm(c_out), nn.ReLU(), nn.Linear(c_out, c_out))


class PointTransformerLayer(nn.Module):
    """Vector self-attention: y_i = sum_j softmax_j(gamma(q_i - k_j + delta_ij)) * (v_j + delta_ij),
    delta_ij = theta(p_i - p_j), over the k nearest neighbours j of i."""

    def __init__(self, channels: int):
        super().__init__()
        self.qkv = nn.Linear(channels, 3 * channels)
        self.pos = nn.Sequential(nn.Linear(3, channels), nn.ReLU(), nn.Linear(channels, channels))
        self.gamma = _mlp(channels, channels)

    def forward(self, x: torch.Tensor, xyz: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
        """x (B, N, C), xyz (B, N, 3), idx (B, N, k) -> (B, N, C)."""
        q, k, v = self.qkv(x).chunk(3, dim=-1)
        delta = self.pos(xyz[:, :, None] - gather(xyz, idx))  # (B, N, k, C)
        attn = torch.softmax(self.gamma(q[:, :, None] - gather(k, idx) + delta), dim=2)
        return (attn * (gather(v, idx) + delta)).sum(2)


class PointTransformerBlock(nn.Module):
    """Residual block: linear -> vector attention -> linear, with layer norms."""

    def __init__(self, channels: int):
        super().__init__()
        self.lin_in = nn.Linear(channels, channels)
        self.attn = PointTransformerLayer(channels)
        self.lin_out = nn.Linear(channels, channels)
        self.norms = nn.ModuleList([nn.LayerNorm(channels) for _ in range(3)])

    def forward(self, x: torch.Tensor, xyz: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
        h = torch.relu(self.norms[0](self.lin_in(x)))
        h = torch.relu(self.norms[1](self.attn(h, xyz, idx)))
        return torch.relu(x + self.norms[2](self.lin_out(h)))


class TransitionDown(nn.Module):
    """Farthest point sampling to N // stride points, then max pooling of projected kNN features."""

    def __init__(self, c_in: int, c_out: int, stride: int, k: int):
        super().__init__()
        self.stride, self.k = stride, k
        self.proj = nn.Sequential(nn.Linear(c_in, c_out), nn.LayerNorm(c_out), nn.ReLU())

    def forward(self, x: torch.Tensor, xyz: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """x (B, N, C_in), xyz (B, N, 3) -> (B, M, C_out), (B, M, 3) with M = max(N // stride, 1)."""
        keep = farthest_point_sampling(xyz, max(xyz.shape[1] // self.stride, 1))
        new_xyz = xyz.gather(1, keep[..., None].expand(-1, -1, 3))
        pooled = gather(self.proj(x), knn(new_xyz, xyz, self.k)).amax(2)
        return pooled, new_xyz


class PointTransformerEncoder(nn.Module):
    """Labelled cloud -> shape code z (B, latent)."""

    def __init__(self, config: NDMConfig):
        super().__init__()
        enc = config.encoder
        self.k, self.use_views = enc.k, enc.use_views
        c = enc.channels
        self.embed = _mlp(3 + len(SURFACES) + (len(VIEWS) if enc.use_views else 0), c[0])
        self.blocks = nn.ModuleList([PointTransformerBlock(ch) for ch in c])
        self.downs = nn.ModuleList([TransitionDown(a, b, enc.stride, enc.k) for a, b in zip(c[:-1], c[1:])])
        self.head = nn.Linear(c[-1], config.latent)

    def forward(self, points: torch.Tensor, labels: torch.Tensor, views: torch.Tensor | None = None) -> torch.Tensor:
        """points (B, N, 3) float, labels (B, N) long in SURFACES order, views (B, N) long in VIEWS order
        (needed iff ``encoder.use_views``) -> z (B, latent)."""
        feats = [points, nn.functional.one_hot(labels, len(SURFACES)).to(points.dtype)]
        if self.use_views:
            if views is None:
                raise ValueError("this model was configured with encoder.use_views: true; pass views (B, N)")
            feats.append(nn.functional.one_hot(views, len(VIEWS)).to(points.dtype))
        x, xyz = self.embed(torch.cat(feats, -1)), points
        x = self.blocks[0](x, xyz, knn(xyz, xyz, self.k))
        for down, block in zip(self.downs, self.blocks[1:]):
            x, xyz = down(x, xyz)
            x = block(x, xyz, knn(xyz, xyz, self.k))
        return self.head(x.mean(1))
