"""Sparse labelled point clouds as CSV: columns ``x,y,z`` (world mm), ``surface``, ``view``, ``plane``."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ndm.anatomy import SURFACES, VIEWS
from ndm.errors import InputError
from ndm.io.atomic import atomic_path

COLUMNS: tuple[str, ...] = ("x", "y", "z", "surface", "view", "plane")


def save_points(path: str | Path, cloud: pd.DataFrame) -> None:
    """Write a cloud with exactly the columns :data:`COLUMNS`, atomically."""
    with atomic_path(path) as tmp:
        cloud.loc[:, list(COLUMNS)].to_csv(tmp, index=False, float_format="%.6f")


def load_points(path: str | Path, min_points_per_surface: int = 1) -> pd.DataFrame:
    """Read and validate a sparse cloud.

    Raises:
        InputError: missing file or column, non-finite coordinates, unknown surface/view names,
            or a surface with fewer than ``min_points_per_surface`` points.
    """
    path = Path(path)
    if not path.exists():
        raise InputError(path, "point file not found", "run the slicing or import stage first")
    try:
        cloud = pd.read_csv(path)
    except Exception as err:
        raise InputError(path, f"not a readable CSV ({err})", f"write columns {','.join(COLUMNS)}") from None
    missing = [c for c in COLUMNS if c not in cloud.columns]
    if missing:
        raise InputError(path, f"missing column(s) {', '.join(missing)}", f"write columns {','.join(COLUMNS)}")
    xyz = cloud[["x", "y", "z"]].to_numpy(dtype=float)
    if not np.all(np.isfinite(xyz)):
        bad = int((~np.isfinite(xyz)).any(axis=1).sum())
        raise InputError(path, f"{bad} point(s) with NaN or infinite coordinates", "drop or fix those rows")
    unknown = sorted(set(cloud["surface"]) - set(SURFACES))
    if unknown:
        raise InputError(path, f"unknown surface name(s) {unknown}", f"use {', '.join(SURFACES)}")
    unknown_views = sorted(set(cloud["view"]) - set(VIEWS))
    if unknown_views:
        raise InputError(path, f"unknown view name(s) {unknown_views}", f"use {', '.join(VIEWS)}")
    for surface in SURFACES:
        count = int((cloud["surface"] == surface).sum())
        if count < min_points_per_surface:
            raise InputError(path, f"surface {surface} has {count} point(s), fewer than {min_points_per_surface}",
                             "check the contours of that surface")
    return cloud.loc[:, list(COLUMNS)].reset_index(drop=True)
