"""LV long-axis length and sphericity index, from a cavity mesh or a label map.

Sphericity index (Mannaerts et al., Eur Heart J 2004;25:680-687, the 3D echo/CMR definition):
``SI = V / (pi L^3 / 6)``, the cavity volume over the volume of the sphere whose diameter is the LV
long-axis length ``L``; 1 for a sphere, ``b^2 / a^2`` for a prolate ellipsoid (semi-axes ``a`` long,
``b, b`` short), about 0.3-0.5 for a normal LV at ED and higher for a dilated, rounder one.

``L`` is the distance along the LV long axis from the basal plane to the farthest cavity point (the apex),
the long axis being the line from the apex to the centre of the basal opening as in
:mod:`ndm.prepare.heart_axes`, the basal plane normal to it through that centre:

- mesh (``lv_endo``): the base centre is the centroid of the largest open boundary loop (the basal ring);
  the apex is the vertex farthest below the ring's least-squares plane; ``L`` is the largest distance of a
  vertex below the plane normal to apex -> base centre. A closed mesh has no base: ``L`` is its extent
  along its principal axis (largest vertex-covariance eigenvector);
- label map: other structures (atria, vessels) set to background first, as every stage does
  (:func:`ndm.io.label_check.keep_structures`; an atrium over the mitral opening would hide the base), then
  the long axis and the basal-opening centre of :func:`ndm.prepare.heart_axes.find_heart_axes`; ``L`` is
  the largest distance below that plane of an LV blood-pool voxel centre plus half the voxel's extent along
  the axis (the voxel reaches past its centre); without a basal opening, the blood pool's extent along its
  principal axis (voxel centres, plus one voxel extent).

On synthetic subjects the ground-truth mesh's ``L`` is about 2 mm (2-3 %) shorter than its mask's: the mesh's
basal ring ends where :mod:`ndm.prepare.surfaces` drops the faces above the basal plane, about 1.3 mm below
the mask's opening centre.
"""

from __future__ import annotations

import math

import numpy as np

from ndm.anatomy import LabelMap
from ndm.errors import InputError
from ndm.geometry.boundary import boundary_loops
from ndm.io.label_check import keep_structures
from ndm.io.nifti import LabelVolume
from ndm.prepare.heart_axes import find_heart_axes, structure_mask, voxel_to_world


def sphericity_index(volume_ml: float, length_mm: float) -> float:
    """``V / (pi L^3 / 6)`` for a volume in mL and a length in mm; NaN when either is missing or not positive."""
    if not (np.isfinite(volume_ml) and np.isfinite(length_mm)) or length_mm <= 0 or volume_ml <= 0:
        return float("nan")
    return float(volume_ml * 1000.0 / (math.pi * length_mm**3 / 6.0))


def _principal_axis(points: np.ndarray) -> np.ndarray:
    """``(3,)`` unit eigenvector of the largest variance of ``(N, 3)`` points."""
    _, _, vt = np.linalg.svd(points - points.mean(axis=0), full_matrices=False)
    return vt[0]


def mesh_long_axis_mm(vertices: np.ndarray, faces: np.ndarray) -> float:
    """LV long-axis length (mm) of an ``lv_endo`` mesh, ``(V, 3)`` vertices in mm and ``(F, 3)`` faces (module
    docstring: basal plane from the largest boundary loop; a closed mesh's principal-axis extent)."""
    vertices = np.asarray(vertices, dtype=float)
    loops = boundary_loops(faces)
    if not loops:
        along = vertices @ _principal_axis(vertices)
        return float(along.max() - along.min())
    ring = vertices[max(loops, key=len)]
    centre = ring.mean(axis=0)
    normal = np.linalg.svd(ring - centre, full_matrices=False)[2][-1]
    if (vertices.mean(axis=0) - centre) @ normal > 0:  # orient apex -> base: the cavity lies below the ring
        normal = -normal
    apex = vertices[np.argmin((vertices - centre) @ normal)]
    axis = (centre - apex) / np.linalg.norm(centre - apex)
    return float(((centre - vertices) @ axis).max())


def label_long_axis_mm(volume: LabelVolume, labels: LabelMap) -> float:
    """LV long-axis length (mm) of a label map's LV blood pool (module docstring); NaN without a blood pool."""
    volume = keep_structures(volume, labels)
    blood = voxel_to_world(volume.affine, np.argwhere(structure_mask(volume, labels, ("lv_blood_pool",))))
    if len(blood) == 0:
        return float("nan")
    try:
        axes = find_heart_axes(volume, labels)
    except InputError:  # no basal opening (a closed cavity) or a structure missing: extent along the blood pool
        axis = _principal_axis(blood)
        along = blood @ axis
        return float(along.max() - along.min() + np.abs(volume.affine[:3, :3].T @ axis).sum())
    half_voxel = 0.5 * float(np.abs(volume.affine[:3, :3].T @ axes.long_axis).sum())
    return float(((axes.base_centre - blood) @ axes.long_axis).max() + half_voxel)
