"""SAX/LAX planes from the heart axes (the paper's set, or an acquisition draw of
:mod:`ndm.prepare.acquisition`), and sparse labelled contour clouds sliced from a label map or from meshes.

Slicing a label map follows the ground-truth meshes (:mod:`ndm.prepare.surfaces`): each structure's Gaussian-smoothed
binary mask is resampled on the plane by linear interpolation (``scipy.ndimage.map_coordinates``), contoured
at 0.5 (``skimage.measure.find_contours``), and every contour point is classified into lv_endo / lv_epi / rv
by :func:`ndm.prepare.surfaces.keep_boundary` with its in-plane outward normal, exactly as the mesh faces.
The pooled points are reduced to ``n_points`` by farthest point sampling (``fpsample``) per (plane, surface)
group, with quotas proportional to the contour length and at least :data:`MIN_POINTS_PER_GROUP` each.

With an :class:`~ndm.prepare.acquisition.Acquisition` the masks are resampled at its pixel size, and after the
sampling (which, like the classification, sees the true positions) every point of a plane moves by that
plane's drawn in-plane shift and by its own in-plane Gaussian noise; dropped slices are not sliced.
:func:`slice_meshes` is the fast path of the same sampling for training augmentation: it cuts the
ground-truth meshes with the planes instead of slicing the mask.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import fpsample
import numpy as np
import pandas as pd
import pyvista as pv
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components, depth_first_order
from scipy.spatial.transform import Rotation
from skimage.measure import find_contours

from ndm.anatomy import SURFACES, LabelMap
from ndm.errors import InputError
from ndm.io.atomic import write_json
from ndm.io.mesh import triangles
from ndm.io.nifti import LabelVolume, load_label_map
from ndm.io.points import save_points
from ndm.prepare.acquisition import (LAX_ANGLES_DEG, SAX_MARGIN, Acquisition, AcquisitionProtocol,
                                     draw_acquisition, sax_name)
from ndm.prepare.heart_axes import (HeartAxes, find_heart_axes, structure_mask, voxel_to_world,
                                    world_to_voxel)
from ndm.prepare.surfaces import RULES, SIGMA_MM, keep_boundary, prepared_volume, smoothed_mask

#: Every (plane, surface) group with contours keeps at least this many points (when it has them).
MIN_POINTS_PER_GROUP = 4
#: Contours are densified so the pool holds at least this many times ``n_points`` before sampling.
OVERSAMPLING = 2
#: Second entropy word of the per-point noise generator (``default_rng([acquisition.seed, NOISE_STREAM])``).
NOISE_STREAM = 1
#: Most planes :func:`slice_meshes` cuts in one call (one bit each of an integer code held exactly in a float64).
MAX_MESH_PLANES = 52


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


def tilted_sax_axes(axes: HeartAxes, tilt_deg: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
    """``(3, 3)`` rows ``normal, axis_u, axis_v`` of a SAX stack tilted ``tilt_deg = (a, b)`` degrees off the LV
    long axis: the frame ``(long_axis, rv, long_axis x rv)`` rotated by ``a`` about ``long_axis x rv`` and ``b``
    about ``-rv`` (one rotation, vector ``a side - b rv``), so the normal leans towards ``rv`` by ``a`` and
    towards ``side`` by ``b`` (to first order) and ``|tilt|`` is its angle to the long axis. ``(0, 0)``: the
    untilted frame."""
    axis, rv = axes.long_axis, axes.rv_direction
    side = np.cross(axis, rv)
    a, b = np.radians(np.asarray(tilt_deg, dtype=float))
    return Rotation.from_rotvec(a * side - b * rv).apply(np.stack([axis, rv, side]))


def _sax_planes(axes: HeartAxes, depths_mm: np.ndarray, tilt_deg: tuple[float, float] = (0.0, 0.0)) -> list[Plane]:
    """SAX planes ``sax00, sax01, ...`` whose common normal is the long axis tilted by ``tilt_deg``
    (:func:`tilted_sax_axes`; ``axis_u`` = the RV direction rotated alike), at ``depths_mm`` from the base
    centre along that normal; each origin is where its plane crosses the long axis."""
    normal, axis_u, axis_v = tilted_sax_axes(axes, tilt_deg)
    cosine = float(normal @ axes.long_axis)
    return [Plane(sax_name(k), "sax", axes.base_centre - depth / cosine * axes.long_axis, normal.copy(),
                  axis_u.copy(), axis_v.copy()) for k, depth in enumerate(depths_mm)]


def _lax_plane(axes: HeartAxes, name: str, theta_deg: float) -> Plane:
    """The LAX plane through the mid long axis containing the long axis and
    ``cos(theta) rv + sin(theta) (long_axis x rv)``."""
    axis, rv = axes.long_axis, axes.rv_direction
    w = np.cos(np.radians(theta_deg)) * rv + np.sin(np.radians(theta_deg)) * np.cross(axis, rv)
    return Plane(name, "lax", 0.5 * (axes.apex + axes.base_centre), np.cross(w, axis), w, axis.copy())


def _rvot_plane(axes: HeartAxes, rv_centre: np.ndarray, tilt_deg: float) -> Plane:
    """The RVOT plane: through ``rv_centre`` (3,) mm, containing ``axis_u = long_axis x rv`` and
    ``axis_v = cos(tilt) long_axis - sin(tilt) rv``, so its basal end leans towards the LV, as the outflow
    tract runs from the RV body basally and medially to the pulmonary valve (docs/acquisition.md)."""
    axis, rv = axes.long_axis, axes.rv_direction
    side = np.cross(axis, rv)
    up = np.cos(np.radians(tilt_deg)) * axis - np.sin(np.radians(tilt_deg)) * rv
    return Plane("rvot", "lax", np.asarray(rv_centre, dtype=float).copy(), np.cross(side, up), side, up)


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
    depths = np.linspace(sax_margin, 1.0 - sax_margin, n_sax) * axes.length_mm
    return _sax_planes(axes, depths) + [_lax_plane(axes, name, theta) for name, theta in angles.items()]


def acquisition_planes(axes: HeartAxes, acquisition: Acquisition, rv_centre: np.ndarray | None = None
                       ) -> list[Plane]:
    """The planes an acquisition images: its SAX slices but the dropped ones, then its LAX views in order.

    Args:
        rv_centre: ``(3,)`` mm, the RV blood-pool centroid; needed only when the draw includes ``rvot``
            (:func:`slice_subject` takes it from the mask; for meshes the RV mesh's ``center_of_mass()``
            is a close stand-in).

    Raises:
        ValueError: ``rvot`` drawn and no ``rv_centre``.
    """
    planes = [p for p in _sax_planes(axes, np.asarray(acquisition.sax_depths_mm), acquisition.sax_tilt_deg)
              if p.name not in acquisition.dropped]
    for name, angle in acquisition.lax_views.items():
        if name != "rvot":
            planes.append(_lax_plane(axes, name, angle))
        elif rv_centre is None:
            raise ValueError("the acquisition images the RVOT view: give rv_centre (the RV centroid, mm)")
        else:
            planes.append(_rvot_plane(axes, rv_centre, angle))
    return planes


def planes_to_json(planes: list[Plane], axes: HeartAxes | None = None,
                   acquisition: Acquisition | None = None) -> dict:
    """``{"units": "mm", "planes": [...], "heart_axes": {...}, "acquisition": {...}}`` (axes and the
    acquisition draw only when given)."""
    out: dict = {"units": "mm", "planes": [plane.to_dict() for plane in planes]}
    if axes is not None:
        out["heart_axes"] = axes.to_dict()
    if acquisition is not None:
        out["acquisition"] = acquisition.to_dict()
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
    """``(M, D)`` polyline -> ``(~M * factor, D)`` with ``factor - 1`` evenly spaced points inserted per segment."""
    if factor <= 1 or len(contour) < 2:
        return contour
    steps = np.arange(factor) / factor
    a, b = contour[:-1], contour[1:]
    inner = (a[:, None, :] + steps[None, :, None] * (b - a)[:, None, :]).reshape(-1, contour.shape[1])
    return np.vstack([inner, contour[-1:]])


def _density_factor(raw_points: int, n_points: int) -> int:
    """Densification factor that makes a pool of ``raw_points`` contour vertices hold at least
    :data:`OVERSAMPLING` x ``n_points`` points."""
    return max(1, int(np.ceil(OVERSAMPLING * n_points / max(raw_points, 1))))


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


def _in_plane(planes: list[Plane], rows: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """``(N, 3)`` world vectors of ``(N, 2)`` in-plane vectors ``uv`` (mm), row ``i`` on ``planes[rows[i]]``."""
    axis_u, axis_v = np.stack([p.axis_u for p in planes]), np.stack([p.axis_v for p in planes])
    return uv[:, :1] * axis_u[rows] + uv[:, 1:] * axis_v[rows]


def _acquisition_shifts(planes: list[Plane], acquisition: Acquisition) -> np.ndarray:
    """``(P, 3)`` world shift (mm) of each plane: its drawn in-plane ``(u, v)`` shift.

    Raises:
        ValueError: a plane the acquisition did not image (a dropped slice, another draw's view).
    """
    missing = [p.name for p in planes if p.name not in acquisition.shifts_mm]
    if missing:
        raise ValueError(f"plane(s) {', '.join(missing)} not imaged by this acquisition "
                         f"(imaged: {', '.join(acquisition.shifts_mm)})")
    uv = np.array([acquisition.shifts_mm[p.name] for p in planes], dtype=float).reshape(-1, 2)
    return _in_plane(planes, np.arange(len(planes)), uv)


def _sample(groups: list[tuple[int, str, np.ndarray]], planes: list[Plane], n_points: int,
            rng: np.random.Generator, shifts: np.ndarray, acquisition: Acquisition | None) -> pd.DataFrame:
    """FPS of each (plane index, surface, ``(N, 3)`` mm pool) group to its quota, moved by its plane's
    ``shifts[p]`` (``(P, 3)`` mm) and, with an acquisition of non-zero noise, by per-point in-plane noise.

    Returns:
        the cloud, columns :data:`ndm.io.points.COLUMNS`, groups in order.
    """
    quotas = _quotas(np.array([len(g[2]) for g in groups]), n_points, MIN_POINTS_PER_GROUP)
    kept = [(p, surface, xyz[_fps(xyz, int(k), rng)] + shifts[p]) for (p, surface, xyz), k in zip(groups, quotas)
            if k > 0]
    counts = [len(chosen) for _, _, chosen in kept]
    rows = np.repeat([p for p, _, _ in kept], counts)
    xyz = np.vstack([chosen for _, _, chosen in kept])
    if acquisition is not None and acquisition.noise_sd_mm > 0:
        noise = np.random.default_rng([acquisition.seed, NOISE_STREAM]).normal(0.0, acquisition.noise_sd_mm,
                                                                                (len(xyz), 2))
        xyz = xyz + _in_plane(planes, rows, noise)
    return pd.DataFrame({"x": xyz[:, 0], "y": xyz[:, 1], "z": xyz[:, 2],
                         "surface": np.repeat([surface for _, surface, _ in kept], counts),
                         "view": [planes[p].view for p in rows], "plane": [planes[p].name for p in rows]})


def _contour_groups(work: LabelVolume, labels: LabelMap, axes: HeartAxes, planes: list[Plane], spacing: float,
                    n_points: int, sigma_mm: float) -> list[tuple[int, str, np.ndarray]]:
    """``(plane index, surface, (N, 3) world mm points)`` of the classified, densified 0.5 contours.

    Contours are densified so the pool holds at least :data:`OVERSAMPLING` x ``n_points`` points.
    """
    masks = {s: smoothed_mask(work, labels, RULES[s].structures, sigma_mm) for s in SURFACES}
    grids = [_plane_grid(work, plane, spacing) for plane in planes]
    images = [{s: _resample(work, masks[s], grid) for s in SURFACES} for grid in grids]
    contours = [{s: find_contours(image, 0.5) for s, image in per_plane.items()} for per_plane in images]
    factor = _density_factor(sum(len(c) for per_plane in contours for lines in per_plane.values() for c in lines),
                             n_points)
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


def _pixel_mm(volume: LabelVolume, in_plane_spacing_mm: float | None, acquisition: Acquisition | None) -> float:
    """The resampling step (mm): the acquisition's pixel, else ``in_plane_spacing_mm``, else the smallest voxel edge.

    Raises:
        ValueError: both an acquisition and ``in_plane_spacing_mm`` given (the draw sets the pixel size).
    """
    if acquisition is not None:
        if in_plane_spacing_mm is not None:
            raise ValueError("the acquisition sets the pixel size: leave in_plane_spacing_mm out")
        in_plane_spacing_mm = acquisition.pixel_mm
    return float(volume.spacing.min()) if in_plane_spacing_mm is None else float(in_plane_spacing_mm)


def slice_cloud(volume: LabelVolume, labels: LabelMap, planes: list[Plane], n_points: int, seed: int,
                misalignment_mm: float = 0.0, in_plane_spacing_mm: float | None = None,
                axes: HeartAxes | None = None, sigma_mm: float = SIGMA_MM,
                acquisition: Acquisition | None = None) -> pd.DataFrame:
    """Sparse labelled contour cloud (world mm) of the planes, reduced to ``n_points`` by FPS.

    Args:
        n_points: total points kept (all of them when the contours hold fewer).
        seed: seeds the FPS start points and the misalignment directions (deterministic).
        misalignment_mm: each plane's points are shifted in-plane by a seeded random vector of this norm
            (breath-hold differences); the classification uses the true positions.
        in_plane_spacing_mm: resampling pixel size; default the volume's smallest voxel edge.
        axes: heart axes (basal plane for the classification); found from the mask when ``None``.
        acquisition: a draw whose planes are ``planes`` (:func:`acquisition_planes`): its pixel size (then
            leave ``in_plane_spacing_mm`` out), its per-plane shifts and its noise are applied after the
            classification and the sampling.

    Returns:
        DataFrame with columns ``x, y, z`` (mm), ``surface``, ``view``, ``plane`` (the plane name).

    Raises:
        InputError: bad labels (see :func:`ndm.prepare.heart_axes.check_labels`) or no contour on any plane.
        ValueError: a plane the acquisition did not image, or an acquisition with ``in_plane_spacing_mm``.
    """
    work = prepared_volume(volume, labels, sigma_mm)
    axes = find_heart_axes(work, labels) if axes is None else axes
    spacing = _pixel_mm(volume, in_plane_spacing_mm, acquisition)
    groups = _contour_groups(work, labels, axes, planes, spacing, n_points, sigma_mm)
    rng = np.random.default_rng(seed)
    shifts = _shifts(planes, misalignment_mm, rng)
    if acquisition is not None:
        shifts = shifts + _acquisition_shifts(planes, acquisition)
    return _sample(groups, planes, n_points, rng, shifts, acquisition)


def _rv_centre(volume: LabelVolume, labels: LabelMap) -> np.ndarray:
    """``(3,)`` world mm centroid of the RV blood-pool voxels."""
    return voxel_to_world(volume.affine, np.argwhere(structure_mask(volume, labels, ("rv_blood_pool",)))).mean(axis=0)


def _subject_planes(volume: LabelVolume, labels: LabelMap, axes: HeartAxes, seed: int, n_sax: int,
                    lax_angles_deg: dict[str, float] | None, protocol: AcquisitionProtocol | None,
                    legacy_settings: bool) -> tuple[list[Plane], Acquisition | None]:
    """The planes of :func:`slice_subject`: the paper's set from ``n_sax`` / ``lax_angles_deg`` (no protocol),
    or those of ``draw_acquisition(protocol, axes, seed)`` and the draw.

    Raises:
        ValueError: a protocol together with non-default ``legacy_settings`` (the protocol sets them all).
    """
    if protocol is None:
        return place_planes(axes, n_sax=n_sax, lax_angles_deg=lax_angles_deg), None
    if legacy_settings:
        raise ValueError("an acquisition protocol sets the planes, shifts and pixel size: leave n_sax, "
                         "lax_angles_deg, misalignment_mm and in_plane_spacing_mm at their defaults")
    acquisition = draw_acquisition(protocol, axes, seed)
    rv_centre = _rv_centre(volume, labels) if "rvot" in acquisition.lax_views else None
    return acquisition_planes(axes, acquisition, rv_centre), acquisition


def slice_subject(mask_path: str | Path | LabelVolume, labels: LabelMap, out_csv: str | Path,
                  out_planes_json: str | Path, n_points: int, seed: int, misalignment_mm: float = 0.0,
                  lax_angles_deg: dict[str, float] | None = None, n_sax: int = 10,
                  in_plane_spacing_mm: float | None = None, axes: HeartAxes | None = None,
                  protocol: AcquisitionProtocol | None = None) -> pd.DataFrame:
    """Load a mask (or take a loaded volume), find its axes unless given, place the planes, slice, and
    write the cloud CSV and planes JSON.

    Without ``protocol`` the planes are the paper's set of ``n_sax`` and ``lax_angles_deg``. With one, the
    acquisition is ``draw_acquisition(protocol, axes, seed)`` (pass ``seed = acquisition_seed(run seed,
    subject, phase)`` for a per-subject draw; it also seeds the FPS) and the planes JSON records it under
    ``acquisition``; the ``paper`` protocol gives the same cloud as no protocol with the same seed.

    Both files are written atomically after everything is computed; if the second write fails the first
    is removed, so no half-finished pair is left.

    Raises:
        ValueError: a protocol with any of ``n_sax``, ``lax_angles_deg``, ``misalignment_mm``,
            ``in_plane_spacing_mm`` changed from its default.
    """
    volume = mask_path if isinstance(mask_path, LabelVolume) else load_label_map(mask_path)
    axes = axes or find_heart_axes(volume, labels)
    legacy = n_sax != 10 or lax_angles_deg is not None or misalignment_mm != 0.0 or in_plane_spacing_mm is not None
    planes, acquisition = _subject_planes(volume, labels, axes, seed, n_sax, lax_angles_deg, protocol, legacy)
    cloud = slice_cloud(volume, labels, planes, n_points, seed, misalignment_mm,
                        in_plane_spacing_mm=in_plane_spacing_mm, axes=axes, acquisition=acquisition)
    save_points(out_csv, cloud)
    try:
        write_json(out_planes_json, planes_to_json(planes, axes, acquisition))
    except BaseException:
        Path(out_csv).unlink(missing_ok=True)
        raise
    return cloud


def _crossings(vertices: np.ndarray, faces: np.ndarray, planes: list[Plane]
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every (triangle, plane) crossing of a mesh: ``(S,)`` plane index, ``(S, 2, 3)`` mm end points of the
    segment the plane cuts from the triangle, ``(S, 2)`` int64 keys of the mesh edges they lie on (unique
    per plane and edge).

    A vertex counts as above a plane when its signed distance is ``> 0``, so a crossed triangle has exactly
    two edges with ends on both sides. Each vertex's sides of all planes are packed into one integer code
    (bit ``p`` = above plane ``p``), so the crossed (triangle, plane) pairs come from three gathers and two XORs.
    """
    if len(planes) > MAX_MESH_PLANES:
        raise ValueError(f"at most {MAX_MESH_PLANES} planes per call, got {len(planes)}")
    faces = np.ascontiguousarray(faces, dtype=np.intp)
    normals = np.stack([p.normal for p in planes])
    d = vertices @ normals.T - np.einsum("ij,ij->i", np.stack([p.origin for p in planes]), normals)  # (V, P)
    above = d > 0.0
    bits = np.arange(len(planes), dtype=np.uint64)
    code = (above.astype(np.float64) @ 2.0 ** np.arange(len(planes))).astype(np.uint64)  # exact below 2**53
    corners = np.take(code, faces)  # (F, 3)
    change = (corners[:, 0] ^ corners[:, 1]) | (corners[:, 1] ^ corners[:, 2])
    crossed = np.nonzero(change)[0]
    face, plane = np.nonzero((change[crossed, None] >> bits) & np.uint64(1))
    corner = faces[crossed[face]]  # (S, 3)
    side = above[corner, plane[:, None]]
    r, c = np.nonzero(side != np.roll(side, -1, axis=1))  # two edges per crossing, in row order
    a, b = corner[r, c].reshape(-1, 2), np.roll(corner, -1, axis=1)[r, c].reshape(-1, 2)
    pl = plane[:, None]
    da, db = d[a, pl], d[b, pl]
    points = vertices[a] + (da / (da - db))[..., None] * (vertices[b] - vertices[a])
    n = np.int64(len(vertices))
    return plane, points, (pl * n + np.minimum(a, b)) * n + np.maximum(a, b)


def _chain(plane: np.ndarray, points: np.ndarray, keys: np.ndarray) -> list[tuple[int, np.ndarray]]:
    """``(plane index, (M, 3) mm polyline)`` of every chain of crossing segments (``(S,)`` plane index,
    ``(S, 2, 3)`` ends, ``(S, 2)`` node keys, as :func:`_crossings` gives them); a closed polyline repeats its
    first point at the end.

    The segments form paths and cycles (every node is a mesh edge shared by at most two crossed triangles;
    nodes of different planes have different keys). One depth-first walk from a virtual root joined to one
    node per component (an end of a path where the component has one) visits each chain in order; a new
    run starts wherever the walk jumps.
    """
    node_keys, inverse = np.unique(keys.ravel(), return_inverse=True)
    seg, n = inverse.reshape(-1, 2), len(node_keys)
    xyz, node_plane = np.empty((n, 3)), np.empty(n, dtype=np.int64)
    xyz[inverse], node_plane[inverse] = points.reshape(-1, 3), np.repeat(plane, 2)
    ends = np.vstack([seg, seg[:, ::-1]])
    adjacency = coo_matrix((np.ones(len(ends)), (ends[:, 0], ends[:, 1])), shape=(n, n)).tocsr()
    _, label = connected_components(adjacency, directed=False)
    order = np.lexsort((np.diff(adjacency.indptr) != 1, label))
    starts = order[np.r_[True, np.diff(label[order]) != 0]]
    edges = np.vstack([seg, np.column_stack([np.full(len(starts), n), starts])])
    graph = coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n + 1, n + 1))
    visit, parent = depth_first_order(graph, n, directed=False, return_predecessors=True)
    visit = visit[1:]
    lines = []
    for run in np.split(visit, np.nonzero(parent[visit[1:]] != visit[:-1])[0] + 1):
        neighbours = adjacency.indices[adjacency.indptr[run[0]]:adjacency.indptr[run[0] + 1]]
        if parent[run[0]] != n:  # a branch of the walk: join it to the node it leaves from
            run = np.r_[parent[run[0]], run]
        elif len(run) > 2 and run[-1] in neighbours:
            run = np.r_[run, run[0]]
        lines.append((int(node_plane[run[-1]]), xyz[run]))
    return lines


def _arc_resample(line: np.ndarray, spacing: float | None) -> np.ndarray:
    """``(M, 3)`` polyline -> vertices evenly spaced along its length at most ``spacing`` mm apart, both ends
    kept (a contour drawn at that pixel size); ``None`` keeps the line as it is."""
    if spacing is None or len(line) < 2:
        return line
    arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(line, axis=0), axis=1))]
    at = np.linspace(0.0, arc[-1], max(int(np.ceil(arc[-1] / spacing)), 1) + 1)
    return np.column_stack([np.interp(at, arc, line[:, k]) for k in range(3)])


def _mesh_groups(meshes: dict[str, pv.PolyData], planes: list[Plane], pixel_mm: float | None,
                 n_points: int) -> list[tuple[int, str, np.ndarray]]:
    """``(plane index, surface, (N, 3) mm pool)`` per plane and surface the meshes cross, in plane then
    :data:`ndm.anatomy.SURFACES` order: the cut polylines resampled at ``pixel_mm`` and densified as the
    mask contours are (:func:`_density_factor`)."""
    lines: dict[tuple[int, str], list[np.ndarray]] = {}
    for surface in SURFACES:
        crossings = _crossings(*triangles(meshes[surface]), planes)
        if len(crossings[0]):
            for p, line in _chain(*crossings):
                lines.setdefault((p, surface), []).append(_arc_resample(line, pixel_mm))
    factor = _density_factor(sum(len(line) for group in lines.values() for line in group), n_points)
    return [(p, surface, np.vstack([_densify(line, factor) for line in lines[p, surface]]))
            for p in range(len(planes)) for surface in SURFACES if (p, surface) in lines]


def slice_meshes(meshes: dict[str, pv.PolyData], planes: list[Plane], acquisition: Acquisition, n_points: int,
                 seed: int) -> pd.DataFrame:
    """Sparse labelled cloud (world mm) of an acquisition cut from the ground-truth meshes: the fast path of
    :func:`slice_cloud` for training augmentation (a new draw per subject and epoch).

    Each surface mesh (``lv_endo``, ``lv_epi``, ``rv`` in world mm) is intersected with each plane (a
    vectorised triangle-plane intersection, the segments chained into polylines), every polyline is
    resampled at the acquisition's pixel size (vertices ``<= pixel_mm`` apart along it, straight between:
    a contour drawn at that resolution; ``pixel_mm`` None keeps the mesh's own crossings), densified and
    reduced to ``n_points`` by FPS exactly as :func:`slice_cloud` does, then shifted and noised as the
    acquisition says. A surface's points are those of its own mesh, so the classification is the
    meshes'; the open bases of lv_epi and rv give no contour on a plane above them.

    Measured (``generate_subject(0, 0)`` ED through ``write_ground_truth``: lv_endo / lv_epi / rv of 16.7k /
    23.8k / 24.2k triangles; the paper's 13 planes; 1,200 points; one thread, median of 100 calls): 16 ms of
    CPU time per call (14 ms at best), against 0.09-0.14 s for :func:`slice_cloud` of the same planes on the
    mask; on the shared 2-core development machine (load ~12) the wall times were 46-49 ms and 0.24-0.38 s.

    Args:
        meshes: surface name -> triangle mesh (world mm), every name of :data:`ndm.anatomy.SURFACES`.
        planes: the acquisition's planes (:func:`acquisition_planes`), dropped slices left out.
        n_points: total points kept (all of them when the contours hold fewer).
        seed: seeds the FPS start points.

    Returns:
        DataFrame with columns :data:`ndm.io.points.COLUMNS`.

    Raises:
        ValueError: no mesh crosses any plane, or a plane the acquisition did not image.
    """
    shifts = _acquisition_shifts(planes, acquisition)
    groups = _mesh_groups(meshes, planes, acquisition.pixel_mm, n_points)
    if not groups:
        raise ValueError("no surface mesh crosses any of the planes: check that meshes and planes share a frame")
    return _sample(groups, planes, n_points, np.random.default_rng(seed), shifts, acquisition)
