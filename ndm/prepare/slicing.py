"""Standard SAX/LAX planes from the heart axes, and sparse labelled contour clouds sliced from a label map.

Slicing follows the ground-truth meshes (:mod:`ndm.prepare.surfaces`): each structure's Gaussian-smoothed
binary mask is resampled on the plane by linear interpolation (``scipy.ndimage.map_coordinates``), contoured
at 0.5 (``skimage.measure.find_contours``), and every contour point is classified into lv_endo / lv_epi / rv
by :func:`ndm.prepare.surfaces.keep_boundary` with its in-plane outward normal, exactly as the mesh faces.
The pooled points are reduced to ``n_points`` by farthest point sampling (``fpsample``) per (plane, surface)
group, with quotas proportional to the contour length and at least :data:`MIN_POINTS_PER_GROUP` each.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import fpsample
import numpy as np
import pandas as pd
from scipy import ndimage
from skimage.measure import find_contours

from ndm.anatomy import SURFACES, LabelMap
from ndm.errors import InputError
from ndm.io.atomic import write_json
from ndm.io.nifti import LabelVolume, load_label_map
from ndm.io.points import COLUMNS, save_points
from ndm.prepare.heart_axes import HeartAxes, find_heart_axes, voxel_to_world, world_to_voxel
from ndm.prepare.surfaces import RULES, SIGMA_MM, keep_boundary, prepared_volume, smoothed_mask

LAX_ANGLES_DEG: dict[str, float] = {"lax4ch": 0.0, "lax2ch": 60.0, "lax3ch": 120.0}
#: Fraction of the apex-base length left free at each end of the SAX stack.
SAX_MARGIN = 0.08
#: Every (plane, surface) group with contours keeps at least this many points (when it has them).
MIN_POINTS_PER_GROUP = 4
#: Contours are densified so the pool holds at least this many times ``n_points`` before sampling.
OVERSAMPLING = 2


@dataclass
class Plane:
    """An imaging plane in world mm: ``origin``, unit ``normal`` and in-plane unit ``axis_u``, ``axis_v``, each (3,)."""

    name: str
    view: str
    origin: np.ndarray
    normal: np.ndarray
    axis_u: np.ndarray
    axis_v: np.ndarray

    def to_dict(self) -> dict:
        return {"name": self.name, "view": self.view,
                **{key: np.asarray(getattr(self, key), dtype=float).tolist()
                   for key in ("origin", "normal", "axis_u", "axis_v")}}

    @classmethod
    def from_dict(cls, data: dict) -> "Plane":
        return cls(name=str(data["name"]), view=str(data["view"]),
                   **{key: np.asarray(data[key], dtype=float) for key in ("origin", "normal", "axis_u", "axis_v")})

    def to_world(self, uv: np.ndarray) -> np.ndarray:
        """``(N, 2)`` in-plane coordinates (mm along ``axis_u``, ``axis_v``) -> ``(N, 3)`` world mm."""
        return self.origin + uv[:, :1] * self.axis_u + uv[:, 1:2] * self.axis_v


def place_planes(axes: HeartAxes, n_sax: int = 10, lax_angles_deg: dict[str, float] | None = None,
                 sax_margin: float = SAX_MARGIN) -> list[Plane]:
    """``n_sax`` SAX planes (``sax00`` most basal) and LAX planes containing the long axis.

    SAX planes are evenly spaced between ``sax_margin * L`` below the base centre and ``sax_margin * L``
    above the apex (``L`` = apex-base length), normal = long axis, ``axis_u`` = RV direction. A LAX plane at
    angle ``theta`` (degrees, about the long axis from the RV direction, right-handed) contains the long
    axis and ``cos(theta) rv + sin(theta) (long_axis x rv)``; the 4-chamber plane (0 deg) contains the RV
    direction.
    """
    angles = LAX_ANGLES_DEG if lax_angles_deg is None else lax_angles_deg
    axis, rv = axes.long_axis, axes.rv_direction
    side = np.cross(axis, rv)
    planes = [Plane(f"sax{k:02d}", "sax", axes.base_centre - t * axes.length_mm * axis,
                    axis.copy(), rv.copy(), side.copy())
              for k, t in enumerate(np.linspace(sax_margin, 1.0 - sax_margin, n_sax))]
    centre = 0.5 * (axes.apex + axes.base_centre)
    for name, theta in angles.items():
        w = np.cos(np.radians(theta)) * rv + np.sin(np.radians(theta)) * side
        planes.append(Plane(name, "lax", centre.copy(), np.cross(w, axis), w, axis.copy()))
    return planes


def planes_to_json(planes: list[Plane], axes: HeartAxes | None = None) -> dict:
    """``{"units": "mm", "planes": [...], "heart_axes": {...}}`` (axes only when given)."""
    out: dict = {"units": "mm", "planes": [plane.to_dict() for plane in planes]}
    if axes is not None:
        out["heart_axes"] = axes.to_dict()
    return out


@dataclass
class _Grid:
    """A pixel grid on a plane: pixel (r, c) sits at in-plane ``(u0 + r h, v0 + c h)`` mm."""

    plane: Plane
    u0: float
    v0: float
    spacing: float
    shape: tuple[int, int]

    def to_world(self, rc: np.ndarray) -> np.ndarray:
        """``(N, 2)`` fractional pixel coordinates -> ``(N, 3)`` world mm."""
        return self.plane.to_world(np.array([self.u0, self.v0]) + self.spacing * rc)

    def outward(self, gradient: tuple[np.ndarray, np.ndarray], rc: np.ndarray) -> np.ndarray:
        """``(N, 3)`` unit world directions of steepest descent of the resampled mask at pixel points ``rc``."""
        g = np.stack([ndimage.map_coordinates(part, rc.T, order=1) for part in gradient], axis=1)
        vec = -(g[:, :1] * self.plane.axis_u + g[:, 1:] * self.plane.axis_v)
        norms = np.linalg.norm(vec, axis=1, keepdims=True)
        return vec / np.where(norms > 0, norms, 1.0)


def _plane_grid(volume: LabelVolume, plane: Plane, spacing: float) -> _Grid:
    """A grid on ``plane`` covering the projection of the (cropped) volume's box."""
    corners = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)], dtype=float)
    rel = voxel_to_world(volume.affine, corners * (np.asarray(volume.data.shape) - 1)) - plane.origin
    u, v = rel @ plane.axis_u, rel @ plane.axis_v
    shape = (int(np.ceil(np.ptp(u) / spacing)) + 1, int(np.ceil(np.ptp(v) / spacing)) + 1)
    return _Grid(plane, float(u.min()), float(v.min()), spacing, shape)


def _resample(volume: LabelVolume, field: np.ndarray, grid: _Grid) -> np.ndarray:
    """``grid.shape`` linear interpolation of a voxel ``field`` (0 outside) on the plane grid."""
    rc = np.indices(grid.shape).reshape(2, -1).T.astype(float)
    ijk = world_to_voxel(volume.affine, grid.to_world(rc))
    return ndimage.map_coordinates(field, ijk.T, order=1, cval=0.0).reshape(grid.shape)


def _densify(contour: np.ndarray, factor: int) -> np.ndarray:
    """``(M, 2)`` polyline -> ``(~M * factor, 2)`` with ``factor - 1`` evenly spaced points inserted per segment."""
    if factor <= 1 or len(contour) < 2:
        return contour
    steps = np.arange(factor) / factor
    a, b = contour[:-1], contour[1:]
    inner = (a[:, None, :] + steps[None, :, None] * (b - a)[:, None, :]).reshape(-1, 2)
    return np.vstack([inner, contour[-1:]])


def _quotas(counts: np.ndarray, n_total: int, min_each: int) -> np.ndarray:
    """Integers ``q <= counts`` summing to ``min(n_total, counts.sum())``: ``min_each`` each, the rest by length."""
    if counts.sum() <= n_total:
        return counts.copy()
    base = np.minimum(counts, min(min_each, n_total // max(len(counts), 1)))
    spare = counts - base
    share = (n_total - base.sum()) * spare / spare.sum()
    quota = base + np.floor(share).astype(int)
    order = np.argsort(-(share - np.floor(share)), kind="stable")
    for g in order[: n_total - quota.sum()]:
        quota[g] += 1
    return quota


def _fps(points: np.ndarray, k: int, rng: np.random.Generator) -> np.ndarray:
    """Indices of ``k`` farthest-point samples of ``(N, 3)`` points, starting from a seeded random point."""
    if k >= len(points):
        return np.arange(len(points))
    return np.sort(fpsample.fps_sampling(points, k, start_idx=int(rng.integers(len(points)))))


def _shifts(planes: list[Plane], misalignment_mm: float, rng: np.random.Generator) -> np.ndarray:
    """``(P, 3)`` in-plane shift of each plane: norm ``misalignment_mm``, seeded random direction."""
    phi = rng.uniform(0.0, 2.0 * np.pi, len(planes))
    return misalignment_mm * np.array([np.cos(a) * p.axis_u + np.sin(a) * p.axis_v for p, a in zip(planes, phi)])


def _contour_groups(work: LabelVolume, labels: LabelMap, axes: HeartAxes, planes: list[Plane], spacing: float,
                    n_points: int, sigma_mm: float) -> list[tuple[int, str, np.ndarray]]:
    """``(plane index, surface, (N, 3) world mm points)`` of the classified, densified 0.5 contours.

    Contours are densified so the pool holds at least :data:`OVERSAMPLING` x ``n_points`` points.
    """
    masks = {s: smoothed_mask(work, labels, RULES[s].structures, sigma_mm) for s in SURFACES}
    grids = [_plane_grid(work, plane, spacing) for plane in planes]
    images = [{s: _resample(work, masks[s], grid) for s in SURFACES} for grid in grids]
    contours = [{s: find_contours(image, 0.5) for s, image in per_plane.items()} for per_plane in images]
    raw = sum(len(c) for per_plane in contours for lines in per_plane.values() for c in lines)
    factor = max(1, int(np.ceil(OVERSAMPLING * n_points / max(raw, 1))))
    groups: list[tuple[int, str, np.ndarray]] = []
    for p, grid in enumerate(grids):
        for surface, lines in contours[p].items():
            if not lines:
                continue
            rc = np.vstack([_densify(line, factor) for line in lines])
            xyz = grid.to_world(rc)
            keep = keep_boundary(work, labels, axes, surface, xyz, grid.outward(np.gradient(images[p][surface]), rc))
            if keep.any():
                groups.append((p, surface, xyz[keep]))
    if not groups:
        raise InputError(work.path, "no contour of lv_endo, lv_epi or rv crosses the planes",
                         "check the heart axes / planes and the labels: map")
    return groups


def slice_cloud(volume: LabelVolume, labels: LabelMap, planes: list[Plane], n_points: int, seed: int,
                misalignment_mm: float = 0.0, in_plane_spacing_mm: float | None = None,
                axes: HeartAxes | None = None, sigma_mm: float = SIGMA_MM) -> pd.DataFrame:
    """Sparse labelled contour cloud (world mm) of the planes, reduced to ``n_points`` by FPS.

    Args:
        n_points: total points kept (all of them when the contours hold fewer).
        seed: seeds the FPS start points and the misalignment directions (deterministic).
        misalignment_mm: each plane's points are shifted in-plane by a seeded random vector of this norm
            (breath-hold differences); the classification uses the true positions.
        in_plane_spacing_mm: resampling pixel size; default the volume's smallest voxel edge.
        axes: heart axes (basal plane for the classification); found from the mask when ``None``.

    Returns:
        DataFrame with columns ``x, y, z`` (mm), ``surface``, ``view``, ``plane`` (the plane name).

    Raises:
        InputError: bad labels (see :func:`ndm.prepare.heart_axes.check_labels`) or no contour on any plane.
    """
    work = prepared_volume(volume, labels, sigma_mm)
    axes = find_heart_axes(work, labels) if axes is None else axes
    spacing = float(volume.spacing.min()) if in_plane_spacing_mm is None else float(in_plane_spacing_mm)
    groups = _contour_groups(work, labels, axes, planes, spacing, n_points, sigma_mm)
    rng = np.random.default_rng(seed)
    shifts = _shifts(planes, misalignment_mm, rng)
    quotas = _quotas(np.array([len(g[2]) for g in groups]), n_points, MIN_POINTS_PER_GROUP)
    frames = []
    for (p, surface, xyz), k in zip(groups, quotas):
        if k == 0:
            continue
        chosen = xyz[_fps(xyz, int(k), rng)] + shifts[p]
        frames.append(pd.DataFrame({"x": chosen[:, 0], "y": chosen[:, 1], "z": chosen[:, 2], "surface": surface,
                                    "view": planes[p].view, "plane": planes[p].name}))
    return pd.concat(frames, ignore_index=True)[list(COLUMNS)]


def slice_subject(mask_path: str | Path | LabelVolume, labels: LabelMap, out_csv: str | Path,
                  out_planes_json: str | Path, n_points: int, seed: int, misalignment_mm: float = 0.0,
                  lax_angles_deg: dict[str, float] | None = None, n_sax: int = 10,
                  in_plane_spacing_mm: float | None = None, axes: HeartAxes | None = None) -> pd.DataFrame:
    """Load a mask (or take a loaded volume), find its axes unless given, place the planes, slice, and
    write the cloud CSV and planes JSON.

    Both files are written atomically after everything is computed; if the second write fails the first
    is removed, so no half-finished pair is left.
    """
    volume = mask_path if isinstance(mask_path, LabelVolume) else load_label_map(mask_path)
    axes = axes or find_heart_axes(volume, labels)
    planes = place_planes(axes, n_sax=n_sax, lax_angles_deg=lax_angles_deg)
    cloud = slice_cloud(volume, labels, planes, n_points, seed, misalignment_mm,
                        in_plane_spacing_mm=in_plane_spacing_mm, axes=axes)
    save_points(out_csv, cloud)
    try:
        write_json(out_planes_json, planes_to_json(planes, axes))
    except BaseException:
        Path(out_csv).unlink(missing_ok=True)
        raise
    return cloud
