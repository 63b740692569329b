"""The cohort's preparation table: volumes from the masks (mask cohorts), point counts per surface and view."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from ndm.anatomy import STRUCTURES, SURFACES, VIEWS, LabelMap
from ndm.io.atomic import atomic_path
from ndm.io.nifti import load_label_map
from ndm.io.points import load_points


def preparation_table(table: pd.DataFrame, labels: LabelMap, points_csvs: list[str],
                      out_csv: str | Path) -> pd.DataFrame:
    """One row per subject and phase (rows of ``table`` in order; ``points_csvs`` follows the same order).
    Voxel-count volumes come from the ``mask`` column; a contour cohort (no such column) has counts only."""
    rows = []
    for record, points_csv in zip(table.to_dict("records"), points_csvs):
        row = {"subject": record["subject"], "phase": record["phase"], "split": record["split"]}
        if "mask" in record:
            volume = load_label_map(record["mask"])
            for structure in STRUCTURES:
                row[f"{structure}_ml"] = round(volume.volume_ml(getattr(labels, structure)), 3)
        cloud = load_points(points_csv)
        for surface in SURFACES:
            for view in VIEWS:
                row[f"n_{surface}_{view}"] = int(((cloud["surface"] == surface) & (cloud["view"] == view)).sum())
        row["n_planes"] = int(cloud["plane"].nunique())
        rows.append(row)
    result = pd.DataFrame(rows)
    with atomic_path(out_csv) as tmp:
        result.to_csv(tmp, index=False)
    return result
