"""Evaluation: surface metrics in millimetres (``ndm.evaluate.metrics``; definitions in ``docs/metrics.md``)."""

from ndm.evaluate.metrics import (
    chamfer_mm,
    emd_mm,
    enf,
    hd95_mm,
    mesh_metrics,
    normal_consistency,
    p2f_mm,
    point_to_mesh_mm,
    sample_surface,
    self_intersection,
)

__all__ = [
    "chamfer_mm",
    "emd_mm",
    "enf",
    "hd95_mm",
    "mesh_metrics",
    "normal_consistency",
    "p2f_mm",
    "point_to_mesh_mm",
    "sample_surface",
    "self_intersection",
]
