"""Heart axes from a label map's own anatomy, and the one voxel <-> world mapping of the package.

The LV long axis comes from the LV (blood pool + myocardium) voxels in world mm, never from the volume
axes, so oblique and flipped affines give the same anatomy. Conventions:

- ``long_axis`` is a unit vector pointing from the apex towards the base;
- the base is where the LV blood pool touches background (the basal opening of the mask);
- ``rv_direction`` is a unit vector orthogonal to ``long_axis`` pointing from the LV towards the RV.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from ndm.anatomy import STRUCTURES, LabelMap
from ndm.errors import InputError
from ndm.io.nifti import LabelVolume

#: Thickness (mm, along the long axis) of the slab of lowest LV voxels averaged into the apex.
APEX_SLAB_MM = 2.0


def voxel_to_world(affine: np.ndarray, ijk: np.ndarray) -> np.ndarray:
    """``(N, 3)`` voxel indices (float allowed) -> ``(N, 3)`` world mm through the ``(4, 4)`` affine."""
    ijk = np.asarray(ijk, dtype=float)
    return ijk @ affine[:3, :3].T + affine[:3, 3]


def world_to_voxel(affine: np.ndarray, xyz: np.ndarray) -> np.ndarray:
    """``(N, 3)`` world mm -> ``(N, 3)`` float voxel indices (inverse of :func:`voxel_to_world`)."""
    xyz = np.asarray(xyz, dtype=float)
    return np.linalg.solve(affine[:3, :3], (xyz - affine[:3, 3]).T).T


def label_at(volume: LabelVolume, xyz: np.ndarray) -> np.ndarray:
    """``(N,)`` labels at ``(N, 3)`` world mm points (nearest voxel; 0 outside the volume)."""
    ijk = np.rint(world_to_voxel(volume.affine, xyz)).astype(np.int64)
    inside = np.all((ijk >= 0) & (ijk < np.asarray(volume.data.shape)), axis=1)
    out = np.zeros(len(ijk), dtype=volume.data.dtype)
    out[inside] = volume.data[tuple(ijk[inside].T)]
    return out


def check_labels(volume: LabelVolume, labels: LabelMap) -> None:
    """Raise ``InputError`` naming the file when the mask is empty or a structure's label is absent."""
    present = np.unique(volume.data)
    present = present[present != 0]
    if present.size == 0:
        raise InputError(volume.path, "mask is empty (every voxel is 0)",
                         "check that the file is the segmentation, not the image or a blank export")
    listing = ", ".join(str(int(v)) for v in present)
    for name in STRUCTURES:
        value = getattr(labels, name)
        if value not in present:
            raise InputError(volume.path, f"label {name}={value} not found (labels present: {listing})",
                             "check the cohort's labels: map")


def structure_mask(volume: LabelVolume, labels: LabelMap, structures: tuple[str, ...]) -> np.ndarray:
    """``(I, J, K)`` bool mask of the union of the named structures (e.g. ``("lv_blood_pool",)``)."""
    return np.isin(volume.data, [getattr(labels, name) for name in structures])


def _world_coords(volume: LabelVolume, mask: np.ndarray) -> np.ndarray:
    """``(N, 3)`` world mm centres of the voxels set in ``mask``."""
    return voxel_to_world(volume.affine, np.argwhere(mask))


def _unit(vector: np.ndarray) -> np.ndarray:
    return vector / np.linalg.norm(vector)


@dataclass
class HeartAxes:
    """LV long axis and RV direction in world mm.

    Attributes:
        apex: ``(3,)`` LV apex (mm).
        base_centre: ``(3,)`` centre of the LV basal opening (mm); the basal plane passes through it.
        long_axis: ``(3,)`` unit vector, apex -> base.
        rv_direction: ``(3,)`` unit vector orthogonal to ``long_axis``, LV -> RV.
    """

    apex: np.ndarray
    base_centre: np.ndarray
    long_axis: np.ndarray
    rv_direction: np.ndarray

    @property
    def length_mm(self) -> float:
        """Apex-to-base-centre distance in mm."""
        return float(np.linalg.norm(self.base_centre - self.apex))

    def height(self, xyz: np.ndarray) -> np.ndarray:
        """``(N,)`` signed distance (mm) of ``(N, 3)`` points above the basal plane (positive towards the atria)."""
        return (np.asarray(xyz, dtype=float) - self.base_centre) @ self.long_axis

    def to_dict(self) -> dict[str, list[float]]:
        return {name: np.asarray(getattr(self, name), dtype=float).tolist()
                for name in ("apex", "base_centre", "long_axis", "rv_direction")}

    @classmethod
    def from_dict(cls, data: dict[str, list[float]]) -> "HeartAxes":
        return cls(**{name: np.asarray(data[name], dtype=float)
                      for name in ("apex", "base_centre", "long_axis", "rv_direction")})


def basal_opening(volume: LabelVolume, labels: LabelMap) -> np.ndarray:
    """``(I, J, K)`` bool: LV blood-pool voxels face-adjacent to background (the basal opening)."""
    blood = volume.data == labels.lv_blood_pool
    background = np.pad(volume.data == 0, 1, constant_values=True)
    near_background = ndimage.binary_dilation(background)[1:-1, 1:-1, 1:-1]
    return blood & near_background


def find_heart_axes(volume: LabelVolume, labels: LabelMap) -> HeartAxes:
    """Find the LV long axis, apex, basal-opening centre and RV direction from the mask's anatomy.

    Steps: principal axis (PCA) of the LV voxels in world mm, oriented towards the basal opening;
    apex = mean of the LV voxels in the lowest :data:`APEX_SLAB_MM` along that axis; the long axis is then
    refined as the line apex -> opening centre; ``rv_direction`` = RV centroid minus LV centroid,
    projected orthogonal to the long axis.

    Raises:
        InputError: a label is missing, or the LV blood pool never touches background (no basal opening).
    """
    check_labels(volume, labels)
    lv = _world_coords(volume, structure_mask(volume, labels, ("lv_blood_pool", "lv_myocardium")))
    opening = _world_coords(volume, basal_opening(volume, labels))
    if len(opening) == 0:
        raise InputError(volume.path, "the LV blood pool never touches background, so the base cannot be found",
                         "give a mask whose LV cavity is open at the base (no myocardial lid)")
    lv_centre = lv.mean(axis=0)
    base_centre = opening.mean(axis=0)
    _, _, vt = np.linalg.svd(lv - lv_centre, full_matrices=False)
    axis = vt[0] if (base_centre - lv_centre) @ vt[0] > 0 else -vt[0]
    along = (lv - base_centre) @ axis
    apex = lv[along < along.min() + APEX_SLAB_MM].mean(axis=0)
    axis = _unit(base_centre - apex)
    rv = _world_coords(volume, volume.data == labels.rv_blood_pool)
    offset = rv.mean(axis=0) - lv_centre
    rv_direction = _unit(offset - (offset @ axis) * axis)
    return HeartAxes(apex=apex, base_centre=base_centre, long_axis=axis, rv_direction=rv_direction)


def basal_plane(axes: HeartAxes) -> tuple[np.ndarray, np.ndarray]:
    """``(point (3,), unit normal (3,))`` of the basal plane; the normal points apex -> base (mm)."""
    return axes.base_centre.copy(), axes.long_axis.copy()
