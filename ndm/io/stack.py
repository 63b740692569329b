"""Segmentations as scanned: a SAX stack of 2-D slices plus LAX slices -> the sparse labelled cloud, its planes
JSON and Simpson's volumes.

A SAX stack is a 3-D NIfTI label map whose third voxel axis steps from slice to slice (8-10 mm apart); a
LAX file holds one slice (or a few) of the same scan. Every slice is placed in world (scanner) mm by its own
file's affine, so SAX and LAX contours share one frame. Per slice and surface:

1. the binary mask of the surface's structures (:data:`ndm.prepare.surfaces.RULES`: lv_endo <- LV blood pool,
   lv_epi <- LV blood pool + myocardium, rv <- RV blood pool), padded by one pixel, is contoured at 0.5 by
   ``skimage.measure.find_contours`` at the image's own pixel size (no smoothing, nothing across slices);
2. every contour vertex lies half-way between two edge-adjacent pixels, one inside the mask and one outside,
   so the classification reads those two pixels' labels directly (no probing): the rules of
   :func:`ndm.prepare.surfaces.keep_boundary` for HR masks, lv_endo = LV blood pool facing myocardium, lv_epi =
   myocardium facing background or RV blood, rv = RV blood pool boundary (free wall facing background, septum
   facing myocardium). A vertex facing another labelled structure (atria, vessels: valve and vessel
   openings) or the image border is on no surface;
3. a LAX slice is checked to share the SAX frame: its plane passes near the SAX heart's centre
   (:data:`MAX_LAX_OFFSET_MM`) and its LV blood pool, where it crosses the stack, lies on the SAX LV
   (:data:`MIN_LAX_LV_OVERLAP`); breath-hold shifts of a few mm pass, another frame does not;
4. on LAX slices the basal rims are removed as the basal plane removes them for HR masks: the plane normal
   to the SAX stack through the mean of the LV blood pool's opening (its boundary facing neither myocardium
   nor the image border, i.e. the mitral valve in a 4/2/3-chamber view); lv_epi and rv vertices above that
   plane less one pixel are dropped. Without LAX slices there is no rim to remove.

A slice without a structure gives no points for it (nothing is invented) and a slice without any gives no
plane. Coordinates are world mm; plane names are ``sax{k:02d}`` (``k`` = the slice's index in the stack file)
and ``lax`` + the view named in the LAX file name (``2ch``, ``3ch``, ``4ch``, ``lvot``, ``rvot``).
"""

from __future__ import annotations

import re
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from skimage.measure import find_contours

from ndm.anatomy import SURFACES, LabelMap
from ndm.errors import InputError
from ndm.io.atomic import write_json
from ndm.io.label_check import check_label_numbers, swapped_lv_rv
from ndm.io.nifti import LabelVolume, load_label_map
from ndm.io.points import COLUMNS, save_points
from ndm.prepare.acquisition import sax_name
from ndm.prepare.slicing import Plane, planes_to_json
from ndm.prepare.surfaces import RULES

#: Structure codes of a slice image: background, the three structures, any other label, the padding.
CODES: dict[str, int] = {"background": 0, "lv_blood_pool": 1, "lv_myocardium": 2, "rv_blood_pool": 3,
                         "other": -1, "border": -2}
#: A LAX slice whose plane lies farther (mm) than this from the SAX heart's centre is in another frame.
MAX_LAX_OFFSET_MM = 50.0
#: At least this share of a LAX slice's LV blood-pool pixels inside the SAX stack must fall on the SAX LV
#: (blood pool or myocardium, nearest voxel); less, or none inside the stack, is another frame of reference.
MIN_LAX_LV_OVERLAP = 0.3
#: Slice spacing (mm, along the slice normal) below which the slices of a stack lie on top of each other.
MIN_SLICE_SPACING_MM = 0.1
#: View names recognised in LAX file names (``seg4_la_4ch_ED.nii.gz`` -> ``lax4ch``).
LAX_VIEW_PATTERN = re.compile(r"(2ch|3ch|4ch|lvot|rvot)", re.IGNORECASE)
STACK_FIX = "write the stack with a valid sform or qform (slice positions in scanner mm)"
#: The fix of wrong label numbers, as the command line gives them (the workflow names the config key instead).
LABELS_FIX = "give --labels with the right preset or NAME=NUMBER,..."


@dataclass
class ImageSlice:
    """One 2-D slice: structure ``codes`` (R, C) int8 of :data:`CODES` and its ``affine`` (4, 4) mapping pixel
    ``(r, c, 0)`` to world mm."""

    name: str
    view: str
    codes: np.ndarray
    affine: np.ndarray

    def to_world(self, rc: np.ndarray) -> np.ndarray:
        """``(N, 2)`` fractional pixel coordinates -> ``(N, 3)`` world mm."""
        return rc @ self.affine[:3, :2].T + self.affine[:3, 3]

    @property
    def pixel_mm(self) -> float:
        """The larger in-plane pixel edge (mm)."""
        return float(np.linalg.norm(self.affine[:3, :2], axis=0).max())

    def plane(self) -> Plane:
        """The slice plane: origin at pixel (0, 0), ``axis_u`` / ``axis_v`` along the rows / columns."""
        u, v = (self.affine[:3, k] / np.linalg.norm(self.affine[:3, k]) for k in (0, 1))
        normal = np.cross(u, v)
        return Plane(self.name, self.view, self.affine[:3, 3].copy(), normal / np.linalg.norm(normal), u, v)


def slice_spacing_mm(affine: np.ndarray) -> float:
    """Distance (mm) between adjacent slices along the slice normal: ``|det A| / |a_0 x a_1|`` of the affine."""
    area = float(np.linalg.norm(np.cross(affine[:3, 0], affine[:3, 1])))
    return float(abs(np.linalg.det(affine[:3, :3]))) / area if area > 0 else 0.0


def load_slices(path: str | Path, what: str) -> LabelVolume:
    """Read a stack or LAX file (``what`` names it in errors); a header without usable slice geometry (slices
    on top of each other, no sform/qform) is an ``InputError``, not a repaired warning as for HR masks."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        volume = load_label_map(path)
    spacing = slice_spacing_mm(volume.affine)
    if volume.warnings or spacing < MIN_SLICE_SPACING_MM:
        raise InputError(path, f"{what} affine puts the slices on top of each other (zero slice spacing along the "
                               f"slice normal) or is missing", STACK_FIX)
    return volume


def structure_codes(data: np.ndarray, labels: LabelMap) -> np.ndarray:
    """Label numbers -> :data:`CODES` (any label but the three is ``other``), same shape, int8."""
    codes = np.where(data == 0, CODES["background"], CODES["other"]).astype(np.int8)
    for name, value in labels.as_dict().items():
        codes[data == value] = CODES[name]
    return codes


def volume_slices(volume: LabelVolume, labels: LabelMap, view: str, names: list[str]) -> list[ImageSlice]:
    """The slices ``volume.data[:, :, k]`` named ``names[k]``, each with its own pixel-to-world affine."""
    codes = structure_codes(volume.data, labels)
    out = []
    for k, name in enumerate(names):
        affine = volume.affine.copy()
        affine[:3, 3] += k * volume.affine[:3, 2]
        out.append(ImageSlice(name, view, codes[:, :, k], affine))
    return out


def _edge_pixels(rc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The two edge-adjacent pixels ``(N, 2)`` int each side of 0.5-contour vertices ``rc`` of a binary image:
    the vertex sits half-way along a row or a column step."""
    on_row_step = np.abs(rc[:, 0] - np.round(rc[:, 0])) > 0.25
    low = np.where(on_row_step[:, None], np.column_stack([np.floor(rc[:, 0]), rc[:, 1]]),
                   np.column_stack([rc[:, 0], np.floor(rc[:, 1])]))
    low = np.round(low).astype(np.int64)
    return low, low + np.where(on_row_step[:, None], [1, 0], [0, 1])


def boundary_vertices(codes: np.ndarray, structures: tuple[str, ...]
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Vertices of the 0.5 contours of the structures' union on one slice: ``(N, 2)`` pixel coordinates and
    the ``(N,)`` codes of the pixel just inside and just outside each (``border`` beyond the image)."""
    padded = np.pad(codes, 1, constant_values=CODES["border"])
    mask = np.isin(padded, [CODES[s] for s in structures])
    lines = [line[:-1] if len(line) > 1 and np.array_equal(line[0], line[-1]) else line
             for line in find_contours(mask.astype(float), 0.5)]
    if not lines:
        return np.empty((0, 2)), np.empty(0, np.int8), np.empty(0, np.int8)
    rc = np.vstack(lines)
    a, b = _edge_pixels(rc)
    code_a, code_b = padded[a[:, 0], a[:, 1]], padded[b[:, 0], b[:, 1]]
    a_inside = mask[a[:, 0], a[:, 1]]
    return rc - 1.0, np.where(a_inside, code_a, code_b), np.where(a_inside, code_b, code_a)


def on_surface(surface: str, inside: np.ndarray, outside: np.ndarray) -> np.ndarray:
    """``(N,)`` bool: the vertices whose inside / outside codes :data:`RULES` assigns to ``surface``; facing
    another structure or the image border is never on a surface."""
    rule = RULES[surface]
    keep = ~np.isin(outside, [CODES["other"], CODES["border"]])
    if rule.outside is not None:
        keep &= np.isin(outside, [CODES[name] for name in rule.outside])
    if rule.inside is not None:
        keep &= inside == CODES[rule.inside]
    return keep


def lv_opening(sl: ImageSlice) -> np.ndarray:
    """``(N, 3)`` world mm vertices where the LV blood pool faces neither myocardium nor the image border."""
    rc, _, outside = boundary_vertices(sl.codes, RULES["lv_endo"].structures)
    opening = ~np.isin(outside, [CODES["lv_myocardium"], CODES["border"]])
    return sl.to_world(rc[opening])


def slice_points(sl: ImageSlice) -> list[tuple[str, np.ndarray]]:
    """``(surface, (N, 3) world mm)`` of the classified contour vertices of one slice, surfaces in order."""
    out = []
    for surface in SURFACES:
        rc, inside, outside = boundary_vertices(sl.codes, RULES[surface].structures)
        keep = on_surface(surface, inside, outside)
        if keep.any():
            out.append((surface, sl.to_world(rc[keep])))
    return out


@dataclass(frozen=True)
class BasalPlane:
    """Points with ``x @ normal > height`` (mm) lie above the base; ``normal`` (3,) points apex -> base."""

    normal: np.ndarray
    height: float

    def below(self, xyz: np.ndarray, margin_mm: float) -> np.ndarray:
        """``(N,)`` bool: ``(N, 3)`` points at least ``margin_mm`` below the plane."""
        return xyz @ self.normal <= self.height - margin_mm


def basal_plane(sax: list[ImageSlice], lax: list[ImageSlice]) -> BasalPlane | None:
    """The plane normal to the SAX stack through the mean LV opening of the LAX slices (apex -> base: away
    from the SAX LV blood pool's centroid); None without LAX openings."""
    openings = [lv_opening(sl) for sl in lax]
    opening = np.vstack(openings) if openings else np.empty((0, 3))
    blood = [sl.to_world(np.argwhere(sl.codes == CODES["lv_blood_pool"]).astype(float)) for sl in sax]
    blood_xyz = np.vstack(blood) if blood else np.empty((0, 3))
    if len(opening) == 0 or len(blood_xyz) == 0:
        return None
    normal = sax[0].plane().normal
    if opening.mean(axis=0) @ normal < blood_xyz.mean(axis=0) @ normal:
        normal = -normal
    return BasalPlane(normal, float((opening @ normal).mean()))


def _lax_names(paths: list[Path], counts: list[int], views: list[str] | None = None) -> list[list[str]]:
    """Plane names of each LAX file's slices: ``lax`` + its view (``views[i]`` where given, else the view in
    its file name, else ``lax00``...), a slice index appended where a file has several, a counter where two
    files name the same view."""
    names: list[list[str]] = []
    taken: set[str] = set()
    for index, (path, count) in enumerate(zip(paths, counts)):
        found = LAX_VIEW_PATTERN.search(path.name)
        view = views[index] if views else (found.group(1).lower() if found else None)
        stem = f"lax{view}" if view else f"lax{index:02d}"
        stem = stem if stem not in taken else f"{stem}_{index}"
        taken.add(stem)
        names.append([stem] if count == 1 else [f"{stem}_{k:02d}" for k in range(count)])
    return names


def _heart_centre(volume: LabelVolume, labels: LabelMap) -> np.ndarray:
    """``(3,)`` world mm centroid of the voxels of the three structures."""
    ijk = np.argwhere(np.isin(volume.data, list(labels.as_dict().values()))).astype(float)
    return ijk.mean(axis=0) @ volume.affine[:3, :3].T + volume.affine[:3, 3]


def lax_lv_overlap(lax: ImageSlice, sax: LabelVolume, sax_labels: LabelMap) -> tuple[int, float]:
    """How the LAX slice's LV blood pool meets the SAX stack: the number of its pixels inside the stack's
    voxel grid (nearest voxel, slices +- half a spacing) and the share of those on the SAX LV (blood pool or
    myocardium; 0 when none is inside)."""
    xyz = lax.to_world(np.argwhere(lax.codes == CODES["lv_blood_pool"]).astype(float))
    ijk = np.rint((xyz - sax.affine[:3, 3]) @ np.linalg.inv(sax.affine[:3, :3]).T).astype(np.int64)
    inside = np.all((ijk >= 0) & (ijk < np.array(sax.data.shape)), axis=1)
    if not inside.any():
        return 0, 0.0
    hit = sax.data[tuple(ijk[inside].T)]
    on_lv = np.isin(hit, [sax_labels.lv_blood_pool, sax_labels.lv_myocardium])
    return int(inside.sum()), float(on_lv.mean())


def _check_frame(lax: ImageSlice, path: Path, sax: LabelVolume, sax_labels: LabelMap, centre: np.ndarray) -> None:
    """``InputError`` when the LAX slice is in another frame than the SAX stack: its plane lies more than
    :data:`MAX_LAX_OFFSET_MM` from the SAX heart centre, or its LV blood pool misses the SAX LV
    (:func:`lax_lv_overlap` below :data:`MIN_LAX_LV_OVERLAP`)."""
    fix = "give LAX and SAX files of one scan, both with scanner-frame affines"
    plane = lax.plane()
    offset = abs(float((centre - plane.origin) @ plane.normal))
    if offset > MAX_LAX_OFFSET_MM:
        raise InputError(path, f"its plane lies {offset:.0f} mm from the centre of the heart in the SAX stack "
                               f"{sax.path} (a LAX slice of the same scan passes within {MAX_LAX_OFFSET_MM:.0f} mm)",
                         fix)
    n_inside, share = lax_lv_overlap(lax, sax, sax_labels)
    if (lax.codes == CODES["lv_blood_pool"]).any() and share < MIN_LAX_LV_OVERLAP:
        where = (f"{100 * share:.0f} % of its {n_inside} LV blood-pool pixels inside the SAX stack {sax.path} "
                 f"fall on the SAX LV (a LAX slice of the same scan: >= {100 * MIN_LAX_LV_OVERLAP:.0f} %)"
                 if n_inside else f"its LV blood pool lies nowhere inside the SAX stack {sax.path}")
        raise InputError(path, f"LAX slice {lax.name} does not overlap the SAX heart: {where}", fix)


def _lax_slices(paths: list[Path], labels: LabelMap, sax: LabelVolume, sax_labels: LabelMap,
                views: list[str] | None = None) -> list[ImageSlice]:
    """Every slice of the LAX files (named by :func:`_lax_names`), checked to show a structure of ``labels``
    and to share the SAX frame."""
    volumes = [load_slices(path, "LAX") for path in paths]
    centre = _heart_centre(sax, sax_labels)
    slices = []
    for path, volume, names in zip(paths, volumes, _lax_names(paths, [v.data.shape[2] for v in volumes], views)):
        check_label_numbers(volume, labels, require_all=False,
                            fix="give --lax-labels when the LAX file numbers its structures differently")
        for sl in volume_slices(volume, labels, "lax", names):
            _check_frame(sl, path, sax, sax_labels, centre)
            slices.append(sl)
    return slices


def stack_cloud(sax: list[ImageSlice], lax: list[ImageSlice]) -> pd.DataFrame:
    """The cloud (columns :data:`ndm.io.points.COLUMNS`) of every slice's classified contour vertices, the
    LAX lv_epi / rv vertices above the basal plane (:func:`basal_plane`) less one pixel dropped."""
    base = basal_plane(sax, lax)
    frames = []
    for sl in sax + lax:
        for surface, xyz in slice_points(sl):
            if sl.view == "lax" and surface != "lv_endo" and base is not None:
                xyz = xyz[base.below(xyz, sl.pixel_mm)]
            if len(xyz):
                frames.append(pd.DataFrame({"x": xyz[:, 0], "y": xyz[:, 1], "z": xyz[:, 2], "surface": surface,
                                            "view": sl.view, "plane": sl.name}))
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(columns=list(COLUMNS))


def simpson_volumes(sax_path: str | Path | LabelVolume, labels: LabelMap) -> dict[str, float]:
    """Simpson's (disc summation) volumes from the SAX segmentation itself: per structure, the sum over slices
    of (pixel area x pixel count) x slice spacing, in mL.

    Returns:
        ``{"lv_blood_pool_ml", "lv_myocardium_ml", "rv_blood_pool_ml", "pixel_area_mm2", "slice_spacing_mm"}``.
    """
    volume = sax_path if isinstance(sax_path, LabelVolume) else load_slices(sax_path, "stack")
    area = float(np.linalg.norm(np.cross(volume.affine[:3, 0], volume.affine[:3, 1])))
    spacing = slice_spacing_mm(volume.affine)
    out = {f"{name}_ml": float(np.count_nonzero(volume.data == value)) * area * spacing / 1000.0
           for name, value in labels.as_dict().items()}
    return {**out, "pixel_area_mm2": area, "slice_spacing_mm": spacing}


def _provenance(sax_path: Path, lax_paths: list[Path], labels: LabelMap, lax_labels: LabelMap,
                volumes: dict[str, float], skipped: list[str]) -> dict:
    """The ``stack`` entry of the planes JSON: inputs, label maps (with their preset), skipped slices, volumes."""
    return {"sax": str(sax_path), "lax": [str(p) for p in lax_paths], "labels": labels.describe(),
            "lax_labels": lax_labels.describe(), "skipped_slices": skipped, "simpson": volumes}


@dataclass(frozen=True)
class StackImport:
    """What :func:`read_scan` reads of one scan: the ``cloud`` (columns :data:`ndm.io.points.COLUMNS`, world
    mm), the planes ``layout`` (``planes_to_json`` + the ``stack`` provenance entry) and the LV/RV-swap
    ``warning`` (None when the numbers look right)."""

    cloud: pd.DataFrame
    layout: dict
    warning: str | None


def read_scan(sax_path: str | Path, lax_paths: list[str | Path] | tuple[str | Path, ...], labels: LabelMap,
              lax_labels: LabelMap | None = None, lax_views: list[str] | None = None,
              labels_fix: str = LABELS_FIX) -> StackImport:
    """Contours of a SAX segmentation stack and its LAX slices (module docstring), nothing written.
    ``lax_labels`` (default ``labels``) numbers the LAX files' structures; ``lax_views`` (one per LAX file,
    e.g. ``4ch``, as a sample sheet's ``lax_4ch`` column says) names their planes, instead of the view found
    in the file names. ``labels_fix`` is the fix an error of the SAX stack's label numbers names.

    Raises:
        InputError: unreadable file, zero slice spacing, a label number missing from the stack (or none of
            them in a LAX file), a LAX file in another frame, or no contour of some surface at all.
    """
    sax_path, lax_paths = Path(sax_path), [Path(p) for p in lax_paths]
    lax_labels = labels if lax_labels is None else lax_labels
    volume = load_slices(sax_path, "stack")
    check_label_numbers(volume, labels, fix=labels_fix)
    sax = volume_slices(volume, labels, "sax", [sax_name(k) for k in range(volume.data.shape[2])])
    lax = _lax_slices(lax_paths, lax_labels, volume, labels, lax_views)
    cloud = stack_cloud(sax, lax)
    missing = [s for s in SURFACES if not (cloud["surface"] == s).any()]
    if missing:
        raise InputError(sax_path, f"no contour of {', '.join(missing)} on any slice", labels_fix)
    with_points = set(cloud["plane"])
    layout = planes_to_json([sl.plane() for sl in sax + lax if sl.name in with_points])
    layout["stack"] = _provenance(sax_path, lax_paths, labels, lax_labels, simpson_volumes(volume, labels),
                                  [sl.name for sl in sax + lax if sl.name not in with_points])
    return StackImport(cloud, layout, swapped_lv_rv(volume, labels))


def import_stack(sax_path: str | Path, lax_paths: list[str | Path] | tuple[str | Path, ...], labels: LabelMap,
                 out_csv: str | Path, out_planes_json: str | Path, lax_labels: LabelMap | None = None,
                 lax_views: list[str] | None = None) -> pd.DataFrame:
    """:func:`read_scan`, its swap warning as a ``UserWarning``, then the cloud CSV (world mm,
    :data:`ndm.io.points.COLUMNS`) and the planes JSON (one plane per slice with points, plus a ``stack``
    entry: inputs, label maps, skipped slices and :func:`simpson_volumes`). Both files are written atomically
    after everything is computed; if the second write fails the first is removed. Returns the cloud.

    Raises:
        InputError: as :func:`read_scan`.
    """
    scan = read_scan(sax_path, lax_paths, labels, lax_labels, lax_views)
    if scan.warning:
        warnings.warn(scan.warning, stacklevel=2)
    save_points(out_csv, scan.cloud)
    try:
        write_json(out_planes_json, scan.layout)
    except BaseException:
        Path(out_csv).unlink(missing_ok=True)
        raise
    return scan.cloud
