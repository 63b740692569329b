"""Clinical indices of cohorts without ground truth (contours, segmentation stacks): per method, from its meshes.

Each method's reconstructions give the capped-mesh volumes of every subject and phase
(:func:`ndm.evaluate.clinical.mesh_volumes`) and, per subject, the indices of
:data:`ndm.evaluate.clinical.INDICES` (:func:`ndm.evaluate.clinical.indices_table`: LV/RV EDV, ESV, EF, LV
mass). A segmentation-stack cohort also has the scan's own answer, Simpson's disc summation of the SAX
segmentation (:func:`ndm.io.stack.simpson_volumes`): its indices stand beside the method's, each column
suffixed ``_simpson`` (e.g. ``lv_edv_ml_simpson``), so no mesh-vs-Simpson number has to be looked up elsewhere.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pandas as pd

from ndm.anatomy import LabelMap
from ndm.evaluate.clinical import INDICES, VOLUMES, indices_table, mesh_volumes
from ndm.io.atomic import atomic_path
from ndm.io.stack import simpson_volumes

#: Suffix of the Simpson's-rule columns.
SIMPSON = "_simpson"
#: :data:`ndm.evaluate.clinical.VOLUMES` key -> the :func:`ndm.io.stack.simpson_volumes` key of the same structure.
SIMPSON_KEYS: dict[str, str] = {"lv_blood_ml": "lv_blood_pool_ml", "lv_myo_ml": "lv_myocardium_ml",
                                "rv_blood_ml": "rv_blood_pool_ml"}


def method_volume_table(cases: list[dict[str, Any]], methods: list[str]) -> pd.DataFrame:
    """Capped-mesh volumes (mL) of every case and method.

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


def simpson_volume_table(cases: list[dict[str, Any]], labels: LabelMap) -> pd.DataFrame:
    """Simpson's volumes (mL) of the SAX stack (``case["sax"]``) of every case: ``subject, phase`` + VOLUMES."""
    rows = []
    for case in cases:
        volumes = simpson_volumes(case["sax"], labels)
        rows.append({"subject": case["subject"], "phase": case["phase"],
                     **{key: volumes[name] for key, name in SIMPSON_KEYS.items()}})
    return pd.DataFrame(rows, columns=["subject", "phase", *VOLUMES])


def cohort_clinical_table(method_volumes: pd.DataFrame, simpson: pd.DataFrame | None = None) -> pd.DataFrame:
    """Per-subject indices of every method and, given Simpson's volumes, Simpson's indices beside them.

    Returns:
        ``method, subject`` + INDICES (+ ``<index>_simpson`` for each index when ``simpson`` is given).
    """
    table = indices_table(method_volumes)
    if simpson is None:
        return table
    reference = indices_table(simpson.assign(method="simpson")).drop(columns="method")
    return table.merge(reference.rename(columns={k: f"{k}{SIMPSON}" for k in INDICES}), on="subject", how="left")


def write_cohort_clinical(cases: list[dict[str, Any]], methods: list[str], out_csv: str | Path,
                          labels: LabelMap | None = None) -> pd.DataFrame:
    """:func:`cohort_clinical_table` of ``cases`` (with ``sax`` and ``labels``: Simpson's columns too) written
    atomically to ``out_csv``; returns it."""
    simpson = simpson_volume_table(cases, labels) if labels is not None else None
    table = cohort_clinical_table(method_volume_table(cases, methods), simpson)
    with atomic_path(out_csv) as tmp:
        table.to_csv(tmp, index=False, float_format="%.6g")
    return table
