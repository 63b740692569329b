"""Cohorts from the config: synthetic ones (subjects known from ``n``) or sample sheets (TSV).

A cohort resolves to one table with a row per subject and phase: ``subject, phase, mask, split``. For a
synthetic cohort the mask column is the path the generator rule writes; for a sheet it is the sheet's
path, relative to the sheet's folder unless absolute.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from ndm.anatomy import PHASES, LabelMap
from ndm.errors import InputError

SPLITS = ("train", "val", "test")
SHEET_COLUMNS = ("subject", "phase", "mask")


@dataclass(frozen=True)
class Cohort:
    """One configured cohort.

    Attributes:
        name: the cohort's key in ``config["cohorts"]``.
        labels: its label map.
        table: one row per subject and phase, columns ``subject, phase, mask, split``.
        synthetic: the generator settings, or ``None`` for a sheet cohort.
    """

    name: str
    labels: LabelMap
    table: pd.DataFrame
    synthetic: dict | None = None

    @property
    def subjects(self) -> list[str]:
        return sorted(self.table["subject"].unique())

    def subjects_in(self, split: str) -> list[str]:
        return sorted(self.table.loc[self.table["split"] == split, "subject"].unique())

    def phases(self, subject: str) -> list[str]:
        return sorted(self.table.loc[self.table["subject"] == subject, "phase"])

    def mask(self, subject: str, phase: str) -> str:
        row = self.table[(self.table["subject"] == subject) & (self.table["phase"] == phase)]
        if row.empty:
            raise KeyError(f"cohort {self.name} has no subject {subject} phase {phase}")
        return str(row["mask"].iloc[0])


def read_sheet(path: str | Path, split_fractions: dict[str, float], seed: int) -> pd.DataFrame:
    """Read and check a cohort sheet; fill a missing ``split`` column by a seeded subject permutation."""
    from ndm.prepare.synthetic import assign_splits

    path = Path(path)
    if not path.exists():
        raise InputError(path, "cohort sheet not found", "fix 'sheet:' in the config")
    sheet = pd.read_csv(path, sep="\t", dtype=str)
    missing = [c for c in SHEET_COLUMNS if c not in sheet.columns]
    if missing:
        raise InputError(path, f"sheet lacks column(s) {', '.join(missing)}",
                         "give tab-separated columns subject, phase, mask (and optionally split)")
    bad_phase = sorted(set(sheet["phase"]) - set(PHASES))
    if bad_phase:
        raise InputError(path, f"unknown phase(s) {bad_phase}", f"use {' or '.join(PHASES)}")
    duplicated = sheet.duplicated(["subject", "phase"])
    if duplicated.any():
        first = sheet[duplicated].iloc[0]
        raise InputError(path, f"subject {first['subject']} phase {first['phase']} is listed twice",
                         "keep one row per subject and phase")
    sheet["mask"] = [m if Path(m).is_absolute() else str((path.parent / m).resolve()) for m in sheet["mask"]]
    if "split" not in sheet.columns or sheet["split"].isna().all():
        subjects = sorted(sheet["subject"].unique())  # assign_splits answers in subject order
        splits = assign_splits(len(subjects), split_fractions, seed).values()
        sheet["split"] = sheet["subject"].map(dict(zip(subjects, splits)))
    bad_split = sorted(set(sheet["split"]) - set(SPLITS))
    if bad_split:
        raise InputError(path, f"unknown split value(s) {bad_split}", f"use {', '.join(SPLITS)}")
    return sheet.loc[:, ["subject", "phase", "mask", "split"]]


def synthetic_table(name: str, settings: dict, seed: int, results: str) -> pd.DataFrame:
    """The subject table of a synthetic cohort, with the generator's output paths as masks."""
    from ndm.prepare.synthetic import assign_splits, subject_ids

    n = int(settings["n"])
    splits = assign_splits(n, settings.get("split", {"train": 0.6, "val": 0.2, "test": 0.2}), seed)
    rows = [{"subject": s, "phase": p, "mask": f"{results}/{name}/data/masks/{s}_{p}.nii.gz", "split": splits[s]}
            for s in subject_ids(n) for p in PHASES]
    return pd.DataFrame(rows)


def selected_cohorts(config: dict) -> list[str]:
    """Names in ``config['cohorts_only']`` (every configured cohort when that list is empty), checked."""
    chosen = config.get("cohorts_only") or list(config["cohorts"])
    unknown = sorted(set(chosen) - set(config["cohorts"]))
    if unknown:
        raise ValueError(f"cohorts_only names unknown cohort(s) {unknown}; configured: {sorted(config['cohorts'])}")
    return list(chosen)


def load_cohorts(config: dict, results: str = "results") -> dict[str, Cohort]:
    """All cohorts of ``config`` (restricted to ``config['cohorts_only']`` when that list is non-empty)."""
    seed = int(config.get("seed", 0))
    chosen = selected_cohorts(config)
    cohorts = {}
    for name in chosen:
        spec = config["cohorts"][name]
        labels = LabelMap.from_mapping(spec["labels"])
        if "synthetic" in spec:
            table = synthetic_table(name, spec["synthetic"], seed, results)
            cohorts[name] = Cohort(name, labels, table, dict(spec["synthetic"]))
        else:
            split = spec.get("split", {"train": 0.6, "val": 0.2, "test": 0.2})
            cohorts[name] = Cohort(name, labels, read_sheet(spec["sheet"], split, seed))
    return cohorts
