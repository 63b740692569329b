"""Analytic bi-ventricular label maps with known surfaces, volumes and axes (test fixtures).

Heart frame (mm): ``z`` is the LV long axis (apex -> base), ``+y`` points from the LV to the RV.

- LV cavity = inside ``lv_inner`` and ``z <= base_z``; LV myocardium = inside ``lv_outer`` and
  ``z <= base_z`` minus the cavity (the cavity is open at the cut);
- RV blood = inside ``rv`` and ``z <= base_z`` minus the inside of ``lv_outer``.

The heart frame is rotated obliquely (fixed Euler angles) and placed in a voxel grid of
1.25 x 1.25 x 2.0 mm whose affine is axis-aligned, oblique, or oblique and mirrored (``det < 0``).

Distances to the ellipsoids are exact (nearest point by bisection on the Lagrange multiplier, Eberly 2013,
to about 1e-9 mm). Volumes: the LV cavity and LV (cavity + myocardium) in closed form (truncated
ellipsoid); the RV blood by integrating exact y-chord lengths over a 0.05 mm (x, z) grid (midpoint rule).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.spatial.transform import Rotation

from ndm.anatomy import LabelMap
from ndm.io.nifti import LabelVolume

SPACING = (1.25, 1.25, 2.0)
LABELS = LabelMap(lv_blood_pool=3, lv_myocardium=1, rv_blood_pool=6)
HEART_EULER_DEG = (40.0, -30.0, 65.0)
AFFINES = ("axis", "oblique", "flipped")


@dataclass(frozen=True)
class Ellipsoid:
    """Axis-aligned ellipsoid in the heart frame: ``centre`` (3,) mm and semi-axes ``radii`` (3,) mm."""

    centre: tuple[float, float, float]
    radii: tuple[float, float, float]

    def level(self, p: np.ndarray) -> np.ndarray:
        """``(N,)`` value of ``sum(((p - c) / r)^2)`` at ``(N, 3)`` heart-frame points (< 1 inside)."""
        return np.sum(((p - np.asarray(self.centre)) / np.asarray(self.radii)) ** 2, axis=-1)

    def gradient(self, p: np.ndarray) -> np.ndarray:
        """``(N, 3)`` unit outward normals of the level sets at ``(N, 3)`` heart-frame points."""
        g = (p - np.asarray(self.centre)) / np.asarray(self.radii) ** 2
        return g / np.linalg.norm(g, axis=1, keepdims=True)

    def distance(self, p: np.ndarray) -> np.ndarray:
        """``(N,)`` exact unsigned distance (mm) from ``(N, 3)`` heart-frame points to the surface."""
        e = np.asarray(self.radii, dtype=float)
        y = np.maximum(np.abs(np.asarray(p, dtype=float) - np.asarray(self.centre)), 1e-12)
        ey = e * y
        k = int(np.argmin(e))
        lo = -e[k] ** 2 + ey[:, k]  # F(lo) >= 0
        hi = -e[k] ** 2 + np.linalg.norm(ey, axis=1)  # F(hi) <= 0
        for _ in range(80):
            mid = 0.5 * (lo + hi)
            positive = np.sum((ey / (mid[:, None] + e ** 2)) ** 2, axis=1) > 1.0
            lo, hi = np.where(positive, mid, lo), np.where(positive, hi, mid)
        t = 0.5 * (lo + hi)
        nearest = e ** 2 * y / (t[:, None] + e ** 2)
        return np.linalg.norm(nearest - y, axis=1)

    def chord(self, x: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper ``y`` (mm) where the line at ``(x, z)`` crosses the ellipsoid (NaN if it misses)."""
        (cx, cy, cz), (a, b, c) = self.centre, self.radii
        inside = 1.0 - ((x - cx) / a) ** 2 - ((z - cz) / c) ** 2
        half = b * np.sqrt(np.where(inside > 0, inside, np.nan))
        return cy - half, cy + half


def truncated_ellipsoid_volume(ell: Ellipsoid, base_z: float) -> float:
    """Closed-form volume (mm^3) of the part of ``ell`` with ``z <= base_z``."""
    a, b, c = ell.radii
    top = float(np.clip(base_z - ell.centre[2], -c, c))
    return float(np.pi * a * b * ((top + c) - (top ** 3 + c ** 3) / (3.0 * c ** 2)))


def chord_volume(inside: Ellipsoid, outside: Ellipsoid | None, base_z: float, step: float = 0.05) -> float:
    """Volume (mm^3) of ``inside`` minus ``outside`` with ``z <= base_z``, from exact y-chords (midpoint rule)."""
    (cx, _, cz), (a, _, c) = inside.centre, inside.radii
    x = np.arange(cx - a + step / 2, cx + a, step)
    total = 0.0
    for z in np.arange(cz - c + step / 2, min(cz + c, base_z), step):
        lo, hi = inside.chord(x, np.full_like(x, z))
        length = np.nan_to_num(hi - lo)
        if outside is not None:
            olo, ohi = outside.chord(x, np.full_like(x, z))
            length -= np.nan_to_num(np.clip(np.minimum(hi, ohi) - np.maximum(lo, olo), 0.0, None))
        total += float(length.sum()) * step * step
    return total


@dataclass
class AnalyticHeart:
    """A label map with its analytic truth; ``rotation`` maps heart-frame vectors to world, ``origin`` is world mm."""

    volume: LabelVolume
    labels: LabelMap
    rotation: np.ndarray
    origin: np.ndarray
    lv_inner: Ellipsoid
    lv_outer: Ellipsoid
    rv: Ellipsoid
    base_z: float

    @property
    def long_axis(self) -> np.ndarray:
        """``(3,)`` true unit long axis (apex -> base) in world."""
        return self.rotation[:, 2]

    @property
    def rv_direction(self) -> np.ndarray:
        """``(3,)`` true unit LV -> RV direction in world (by symmetry, the heart frame's +y)."""
        return self.rotation[:, 1]

    def to_heart(self, xyz: np.ndarray) -> np.ndarray:
        """``(N, 3)`` world mm -> heart-frame mm."""
        return (np.asarray(xyz, dtype=float) - self.origin) @ self.rotation

    def distance(self, surface: str, xyz: np.ndarray) -> np.ndarray:
        """``(N,)`` distance (mm) of ``(N, 3)`` world points to the analytic surface.

        ``rv`` is measured to the nearer of the RV ellipsoid (free wall) and the LV outer ellipsoid (septum).
        """
        p = self.to_heart(xyz)
        if surface == "lv_endo":
            return self.lv_inner.distance(p)
        if surface == "lv_epi":
            return self.lv_outer.distance(p)
        return np.minimum(self.rv.distance(p), self.lv_outer.distance(p))

    def outward(self, surface: str, xyz: np.ndarray) -> np.ndarray:
        """``(N, 3)`` true unit outward normals (world) of the structure bounded by ``surface`` at world points.

        For ``rv`` the RV blood pool's outward normal: the RV ellipsoid's on the free wall, minus the LV
        outer ellipsoid's on the septum (whichever surface is nearer).
        """
        p = self.to_heart(xyz)
        if surface == "lv_endo":
            normals = self.lv_inner.gradient(p)
        elif surface == "lv_epi":
            normals = self.lv_outer.gradient(p)
        else:
            septum = self.lv_outer.distance(p) < self.rv.distance(p)
            normals = np.where(septum[:, None], -self.lv_outer.gradient(p), self.rv.gradient(p))
        return normals @ self.rotation.T

    def volume_ml(self, structure: str) -> float:
        """Analytic volume (mL) of ``lv_blood_pool``, ``lv`` (cavity + myocardium) or ``rv_blood_pool``."""
        if structure == "lv_blood_pool":
            return truncated_ellipsoid_volume(self.lv_inner, self.base_z) / 1000.0
        if structure == "lv":
            return truncated_ellipsoid_volume(self.lv_outer, self.base_z) / 1000.0
        return chord_volume(self.rv, self.lv_outer, self.base_z) / 1000.0


def _voxel_axes(kind: str) -> np.ndarray:
    """``(3, 3)`` voxel-axis directions (columns) of the affine for ``kind`` in :data:`AFFINES`."""
    if kind == "axis":
        return np.eye(3)
    oblique = Rotation.from_euler("zx", [20.0, -15.0], degrees=True).as_matrix()
    return oblique if kind == "oblique" else oblique @ np.diag([-1.0, 1.0, 1.0])


@lru_cache(maxsize=None)
def analytic_heart(affine_kind: str = "oblique", margin_voxels: int = 4) -> AnalyticHeart:
    """Build the analytic heart on a grid of :data:`SPACING`; see the module docstring."""
    lv_inner = Ellipsoid((0.0, 0.0, 0.0), (25.0, 23.0, 50.0))
    lv_outer = Ellipsoid((0.0, 0.0, 0.0), (33.0, 31.0, 58.0))
    rv = Ellipsoid((0.0, 30.0, -6.0), (34.0, 22.0, 46.0))
    base_z = 22.0
    rotation = Rotation.from_euler("xyz", HEART_EULER_DEG, degrees=True).as_matrix()
    origin = np.array([12.0, -20.0, 35.0])
    linear = _voxel_axes(affine_kind) @ np.diag(SPACING)
    corners = np.array([[x, y, z] for x in (-34, 34) for y in (-31, 52) for z in (-58, base_z)], dtype=float)
    corner_ijk = np.linalg.solve(linear, (corners @ rotation.T + origin).T).T
    lo = np.floor(corner_ijk.min(axis=0)) - margin_voxels
    shape = tuple(int(s) for s in np.ceil(corner_ijk.max(axis=0)) - lo + margin_voxels + 1)
    affine = np.eye(4)
    affine[:3, :3] = linear
    affine[:3, 3] = linear @ lo
    ijk = np.indices(shape).reshape(3, -1).T
    p = (ijk @ linear.T + affine[:3, 3] - origin) @ rotation
    below = p[:, 2] <= base_z
    in_outer = (lv_outer.level(p) <= 1.0) & below
    data = np.zeros(len(p), dtype=np.int16)
    data[in_outer] = LABELS.lv_myocardium
    data[(lv_inner.level(p) <= 1.0) & below] = LABELS.lv_blood_pool
    data[(rv.level(p) <= 1.0) & below & ~in_outer] = LABELS.rv_blood_pool
    volume = LabelVolume(data=data.reshape(shape), affine=affine, path=f"analytic_{affine_kind}.nii.gz")
    return AnalyticHeart(volume, LABELS, rotation, origin, lv_inner, lv_outer, rv, base_z)
