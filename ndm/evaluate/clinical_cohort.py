"""Clinical indices of cohorts without ground truth (contours, segmentation stacks): per method, from its meshes.

Each method's reconstructions give the capped-mesh volumes of every subject and phase
(:func:`ndm.evaluate.clinical.mesh_volumes`) and, per subject, the indices of
:data:`ndm.evaluate.clinical.INDICES` (:func:`ndm.evaluate.clinical.indices_table`: LV/RV EDV, ESV, EF, SV,
LV mass, sphericity). A segmentation-stack cohort also has the scan's own answer, Simpson's disc summation of
the SAX segmentation: its table is :func:`ndm.evaluate.simpson.simpson_table`, each index beside its
``<index>_simpson`` and ``<index>_diff`` (mesh minus Simpson's).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pandas as pd

from ndm.anatomy import LabelMap
from ndm.evaluate.clinical import VOLUMES, indices_table, mesh_volumes
from ndm.evaluate.simpson import simpson_table, stack_volumes
from ndm.io.atomic import atomic_path


def method_volume_table(cases: list[dict[str, Any]], methods: list[str]) -> pd.DataFrame:
    """Capped-mesh volumes (mL) and LV lengths (mm) of every case and method.

    Args:
        cases: one dict per subject-phase: ``subject``, ``phase``, ``recon_dirs`` (method -> folder with
            ``lv_endo.vtp``, ``lv_epi.vtp``, ``rv.vtp`` in mm).
        methods: the methods, in table order.

    Returns:
        ``method, subject, phase`` + :data:`~ndm.evaluate.clinical.VOLUMES`, one row per method and case.
    """
    rows = [{"method": m, "subject": c["subject"], "phase": c["phase"], **mesh_volumes(c["recon_dirs"][m])}
            for m in methods for c in cases]
    return pd.DataFrame(rows, columns=["method", "subject", "phase", *VOLUMES])


def cohort_clinical_table(cases: list[dict[str, Any]], methods: list[str], labels: LabelMap | None = None
                          ) -> pd.DataFrame:
    """Per method and subject, the indices of its meshes; with ``labels`` (a stack cohort, each case with its
    SAX stack ``sax``) beside Simpson's (:func:`ndm.evaluate.simpson.simpson_table`).

    Returns:
        ``method, subject`` + INDICES, or the columns of :func:`~ndm.evaluate.simpson.simpson_table`.
    """
    volumes = method_volume_table(cases, methods)
    if labels is None:
        return indices_table(volumes)
    return simpson_table(volumes, stack_volumes([{**case, "labels": labels} for case in cases]))


def write_cohort_clinical(cases: list[dict[str, Any]], methods: list[str], out_csv: str | Path,
                          labels: LabelMap | None = None) -> pd.DataFrame:
    """:func:`cohort_clinical_table`, written atomically to ``out_csv``; returns it."""
    table = cohort_clinical_table(cases, methods, labels)
    with atomic_path(out_csv) as tmp:
        table.to_csv(tmp, index=False, float_format="%.6g")
    return table
