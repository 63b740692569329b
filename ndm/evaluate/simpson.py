"""Stack inputs: the Simpson's (disc-summation) volumes of the SAX segmentation itself beside the capped-mesh
volumes of its reconstructions, as one table of clinical indices.

The reference is what a CMR reader reports from the same segmentation (:func:`ndm.io.stack.simpson_volumes`:
pixel area x pixel count x slice spacing per structure), so ``lv_edv_ml`` next to ``lv_edv_ml_simpson`` shows
how far a reconstruction's surfaces move the volumes away from the contours they were fitted to. Every index
of :data:`ndm.evaluate.clinical.INDICES` that volumes alone give is compared (not the sphericity: a disc sum
has no long axis).
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from ndm.evaluate.clinical import INDICES, VOLUMES, indices_table
from ndm.evaluate.subject import VOLUME_KEYS, read_tables
from ndm.io.atomic import atomic_path
from ndm.io.stack import simpson_volumes

#: ``simpson_volumes`` keys -> the volume columns of the clinical tables.
SIMPSON_COLUMNS: dict[str, str] = {"lv_blood_pool_ml": "lv_blood_ml", "lv_myocardium_ml": "lv_myo_ml",
                                   "rv_blood_pool_ml": "rv_blood_ml"}
#: The indices compared: those that volumes alone give.
SIMPSON_INDICES: tuple[str, ...] = tuple(k for k in INDICES if not k.startswith("lv_sphericity"))


def stack_volumes(stacks: list[dict]) -> pd.DataFrame:
    """Simpson's volumes of SAX stacks.

    Args:
        stacks: dicts with ``subject, phase, sax`` (the SAX label-map stack) and ``labels`` (its ``LabelMap``).

    Returns:
        ``subject, phase, lv_blood_ml, lv_myo_ml, rv_blood_ml`` (mL), one row per stack.
    """
    rows = []
    for stack in stacks:
        volumes = simpson_volumes(stack["sax"], stack["labels"])
        rows.append({"subject": stack["subject"], "phase": stack["phase"],
                     **{column: volumes[key] for key, column in SIMPSON_COLUMNS.items()}})
    return pd.DataFrame(rows, columns=["subject", "phase", *SIMPSON_COLUMNS.values()])


def simpson_table(method_volumes: pd.DataFrame, simpson: pd.DataFrame) -> pd.DataFrame:
    """Per method and subject, each index from the meshes beside the same index from Simpson's volumes.

    Args:
        method_volumes: ``method, subject, phase`` + ``VOLUMES`` (capped meshes; ``volumes.csv`` of
            ``ndm.evaluate.subject.evaluate_method``).
        simpson: ``subject, phase, lv_blood_ml, lv_myo_ml, rv_blood_ml`` (:func:`stack_volumes`).

    Returns:
        ``method, subject``, then per index of :data:`SIMPSON_INDICES` the columns ``<index>`` (mesh),
        ``<index>_simpson`` and ``<index>_diff`` (mesh minus Simpson's; mL, g or EF points).
    """
    mesh = indices_table(method_volumes)
    reference = indices_table(simpson.assign(method="simpson")).drop(columns="method")
    table = mesh.merge(reference.rename(columns={k: f"{k}_simpson" for k in INDICES}), on="subject", how="left")
    columns = ["method", "subject"]
    for k in SIMPSON_INDICES:
        table[f"{k}_diff"] = table[k] - table[f"{k}_simpson"]
        columns += [k, f"{k}_simpson", f"{k}_diff"]
    return table[columns]


def write_simpson_table(volumes_csvs: list[str | Path], stacks: list[dict], out_csv: str | Path) -> pd.DataFrame:
    """Write :func:`simpson_table` of the methods' ``volumes.csv`` tables and the cohort's stacks (atomically).

    Args:
        volumes_csvs: per-method capped-mesh volume tables (``evaluate_method``).
        stacks: as :func:`stack_volumes`.
        out_csv: the output CSV (e.g. ``results/{cohort}/tables/simpson.csv``).
    """
    volumes = read_tables(volumes_csvs)
    if volumes.empty:
        volumes = pd.DataFrame(columns=[*VOLUME_KEYS, *VOLUMES])
    table = simpson_table(volumes, stack_volumes(stacks))
    with atomic_path(out_csv) as tmp:
        table.to_csv(tmp, index=False, float_format="%.6g")
    return table
