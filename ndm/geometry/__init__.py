"""Geometry shared by every stage: open boundary loops and edge-sharing face pairs, area-uniform sampling, point and
point-to-mesh distances, self-intersection.

Used by preparation (dense ground-truth targets), training (validation Chamfer), evaluation (metrics,
registration, fidelity) and the baselines. Everything is in the units of the input coordinates (world
millimetres in NDM). Meshes are ``vertices (V, 3)`` float and ``faces (F, 3)`` int; point sets ``(N, 3)``.
"""

from ndm.geometry.boundary import boundary_loops, edge_face_pairs
from ndm.geometry.distance import chamfer_mm, hd95_mm, point_to_mesh_mm
from ndm.geometry.intersection import self_intersection
from ndm.geometry.sampling import face_normals, sample_surface
from ndm.geometry.spatial import ball_pairs, nearest_distances

__all__ = ["ball_pairs", "boundary_loops", "chamfer_mm", "edge_face_pairs", "face_normals", "hd95_mm",
           "nearest_distances", "point_to_mesh_mm", "sample_surface", "self_intersection"]
