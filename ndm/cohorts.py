"""Cohorts from the config: synthetic ones (subjects known from ``n``) or sample sheets (TSV).

A cohort resolves to one table with a row per subject and phase. Four kinds:

- ``synthetic``: ``subject, phase, mask, split``; the mask column is the path the generator rule writes.
- ``masks`` (a sheet of HR label maps): ``subject, phase, mask, split``.
- ``contours`` (a sheet of biv-me guide-point files, ``type: contours`` in the config):
  ``subject, phase, gp, slices, split`` and optionally the peer tool's fitted meshes ``peer_lv_endo,
  peer_lv_epi, peer_rv`` (compared with ours by data fidelity).
- ``stacks`` (a sheet of segmentations as scanned, ``type: stacks``): ``subject, phase, sax, split`` and
  optionally ``lax_2ch, lax_3ch, lax_4ch``: a SAX stack label map and its LAX slices (``ndm import-stack``).

``labels:`` is a preset name (``ukbb``, ``acdc``, ...: :data:`ndm.anatomy.LABEL_PRESETS`) or the mapping
``{lv_blood_pool: N, lv_myocardium: N, rv_blood_pool: N}``; contour cohorts need none.

Paths in a sheet are relative to the sheet's folder unless absolute.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pandas as pd

from ndm.anatomy import LABEL_PRESETS, PHASES, LabelMap
from ndm.errors import InputError

SPLITS = ("train", "val", "test")
KINDS = ("synthetic", "masks", "contours", "stacks")
SHEET_COLUMNS = {"masks": ("subject", "phase", "mask"), "contours": ("subject", "phase", "gp", "slices"),
                 "stacks": ("subject", "phase", "sax")}
PEER_COLUMNS = ("peer_lv_endo", "peer_lv_epi", "peer_rv")
#: Optional LAX columns of a stack sheet, one LAX segmentation file each.
LAX_COLUMNS = ("lax_2ch", "lax_3ch", "lax_4ch")
#: Optional columns kept per kind (besides ``split``).
OPTIONAL_COLUMNS = {"masks": (), "contours": PEER_COLUMNS, "stacks": LAX_COLUMNS}
#: Kinds whose inputs are label maps with ground truth (HR masks).
MASK_KINDS = ("synthetic", "masks")
#: Kinds that need ``labels:``.
LABELLED_KINDS = ("synthetic", "masks", "stacks")
PATH_COLUMNS = ("mask", "gp", "slices", "sax") + LAX_COLUMNS + PEER_COLUMNS
#: Where the synthesis rule writes a synthetic cohort's masks (the workflow's layout uses the same pattern).
SYNTHETIC_MASK = "{results}/{cohort}/data/masks/{subject}_{phase}.nii.gz"



def subject_ids(n: int) -> list[str]:
    """``["sub-000", "sub-001", ...]``: three digits, more once ``n > 1000``."""
    width = max(3, len(str(max(n - 1, 0))))
    return [f"sub-{i:0{width}d}" for i in range(n)]


def assign_splits(n: int, fractions: Mapping[str, float], seed: int) -> dict[str, str]:
    """Assign the subjects of :func:`subject_ids` to splits by a seeded permutation.

    Each split other than ``train`` (or, without one, the largest) gets ``round(n * fraction)`` subjects,
    at least one when its fraction is positive and the remainder split keeps one; the remainder split
    takes the rest. Returns ``{subject: split}`` in subject order.

    Raises:
        ValueError: fractions negative, or not summing to 1.
    """
    if not fractions or any(f < 0 for f in fractions.values()) or abs(sum(fractions.values()) - 1.0) > 1e-6:
        raise ValueError(f"split fractions must be non-negative and sum to 1, got {dict(fractions)}")
    names = list(fractions)
    rest = "train" if "train" in fractions else max(names, key=lambda k: fractions[k])
    counts = {name: int(round(n * fractions[name])) for name in names if name != rest}
    for name in sorted(counts, key=lambda k: (k != "test", k)):  # test first, then the others
        if fractions[name] > 0 and counts[name] == 0 and n - sum(counts.values()) > 1:
            counts[name] = 1
    while sum(counts.values()) > n:  # rounding overshoot on tiny cohorts: trim the largest
        counts[max(counts, key=lambda k: counts[k])] -= 1
    counts[rest] = n - sum(counts.values())
    order = np.random.default_rng(np.random.SeedSequence([seed, 0x5B117])).permutation(n)
    ids = subject_ids(n)
    result: dict[str, str] = {}
    start = 0
    for name in names:
        for i in order[start:start + counts[name]]:
            result[ids[int(i)]] = name
        start += counts[name]
    return {sid: result[sid] for sid in ids}


@dataclass(frozen=True)
class Cohort:
    """One configured cohort.

    Attributes:
        name: the cohort's key in ``config["cohorts"]``.
        labels: its label map (None for a contour cohort: contour types name the surfaces).
        table: one row per subject and phase (columns by kind, see the module docstring).
        kind: ``synthetic``, ``masks``, ``contours`` or ``stacks``.
        synthetic: the generator settings, or ``None`` for a sheet cohort.
    """

    name: str
    labels: LabelMap | None
    table: pd.DataFrame
    kind: str = "masks"
    synthetic: dict | None = None

    @property
    def has_masks(self) -> bool:
        """True when the cohort's inputs are HR label maps (ground truth exists), False for contours and stacks."""
        return self.kind in MASK_KINDS

    @property
    def has_peer(self) -> bool:
        """True when a contour sheet lists the peer tool's meshes for every row."""
        return all(c in self.table.columns and self.table[c].notna().all() for c in PEER_COLUMNS)

    @property
    def subjects(self) -> list[str]:
        return sorted(self.table["subject"].unique())

    @property
    def subject_phases(self) -> list[tuple[str, str]]:
        """(subject, phase) pairs, in sheet order."""
        return list(zip(self.table["subject"], self.table["phase"]))

    def subjects_in(self, split: str) -> list[str]:
        return sorted(self.table.loc[self.table["split"] == split, "subject"].unique())

    def phases(self, subject: str) -> list[str]:
        return sorted(self.table.loc[self.table["subject"] == subject, "phase"])

    def row(self, subject: str, phase: str) -> pd.Series:
        row = self.table[(self.table["subject"] == subject) & (self.table["phase"] == phase)]
        if row.empty:
            raise KeyError(f"cohort {self.name} has no subject {subject} phase {phase}")
        return row.iloc[0]

    def mask(self, subject: str, phase: str) -> str:
        return str(self.row(subject, phase)["mask"])

    def stack_files(self, subject: str, phase: str) -> dict[str, str]:
        """The SAX stack (``sax``) and each LAX file the sheet lists (``lax_2ch``, ...) of one subject-phase."""
        row = self.row(subject, phase)
        return {c: str(row[c]) for c in ("sax",) + LAX_COLUMNS if c in row.index and isinstance(row[c], str)}

    def inputs(self, subject: str, phase: str) -> list[str]:
        """The input files of one subject-phase: its mask, its GP and slice-info files, or its SAX stack and
        LAX files (the first is the one QC names)."""
        if self.kind == "stacks":
            return list(self.stack_files(subject, phase).values())
        row = self.row(subject, phase)
        return [str(row["mask"])] if self.has_masks else [str(row["gp"]), str(row["slices"])]

    def without(self, subjects: set[str]) -> "Cohort":
        """The same cohort without ``subjects`` (e.g. those whose inputs QC rejected)."""
        return replace(self, table=self.table[~self.table["subject"].isin(subjects)].reset_index(drop=True))


def read_sheet(path: str | Path, split_fractions: dict[str, float], seed: int, kind: str = "masks") -> pd.DataFrame:
    """Read and check a cohort sheet of ``kind`` (``masks``, ``contours`` or ``stacks``); fill a missing
    ``split`` column by a seeded subject permutation."""
    path = Path(path)
    if not path.exists():
        raise InputError(path, "cohort sheet not found", "fix 'sheet:' in the config")
    if kind not in SHEET_COLUMNS:
        raise ValueError(f"unknown cohort type {kind!r}; use {' or '.join(SHEET_COLUMNS)}")
    sheet = pd.read_csv(path, sep="\t", dtype=str)
    missing = [c for c in SHEET_COLUMNS[kind] if c not in sheet.columns]
    if missing:
        raise InputError(path, f"{kind} sheet lacks column(s) {', '.join(missing)}",
                         f"give tab-separated columns {', '.join(SHEET_COLUMNS[kind])} (and optionally split)")
    bad_phase = sorted(set(sheet["phase"]) - set(PHASES))
    if bad_phase:
        raise InputError(path, f"unknown phase(s) {bad_phase}", f"use {' or '.join(PHASES)}")
    duplicated = sheet.duplicated(["subject", "phase"])
    if duplicated.any():
        first = sheet[duplicated].iloc[0]
        raise InputError(path, f"subject {first['subject']} phase {first['phase']} is listed twice",
                         "keep one row per subject and phase")
    for column in (c for c in PATH_COLUMNS if c in sheet.columns):
        sheet[column] = [m if not isinstance(m, str) or Path(m).is_absolute() else str((path.parent / m).resolve())
                         for m in sheet[column]]
    if "split" not in sheet.columns or sheet["split"].isna().all():
        subjects = sorted(sheet["subject"].unique())  # assign_splits answers in subject order
        splits = assign_splits(len(subjects), split_fractions, seed).values()
        sheet["split"] = sheet["subject"].map(dict(zip(subjects, splits)))
    bad_split = sorted(set(sheet["split"]) - set(SPLITS))
    if bad_split:
        raise InputError(path, f"unknown split value(s) {bad_split}", f"use {', '.join(SPLITS)}")
    keep = list(SHEET_COLUMNS[kind]) + ["split"] + [c for c in OPTIONAL_COLUMNS[kind] if c in sheet.columns]
    return sheet.loc[:, keep]


def synthetic_table(name: str, settings: dict, seed: int, results: str) -> pd.DataFrame:
    """The subject table of a synthetic cohort, with the generator's output paths as masks."""
    n = int(settings["n"])
    splits = assign_splits(n, settings.get("split", {"train": 0.6, "val": 0.2, "test": 0.2}), seed)
    rows = [{"subject": s, "phase": p, "split": splits[s],
             "mask": SYNTHETIC_MASK.format(results=results, cohort=name, subject=s, phase=p)}
            for s in subject_ids(n) for p in PHASES]
    return pd.DataFrame(rows)


def selected_cohorts(config: dict) -> list[str]:
    """Names in ``config['cohorts_only']`` (every configured cohort when that list is empty), checked."""
    chosen = config.get("cohorts_only") or list(config["cohorts"])
    unknown = sorted(set(chosen) - set(config["cohorts"]))
    if unknown:
        raise ValueError(f"cohorts_only names unknown cohort(s) {unknown}; configured: {sorted(config['cohorts'])}")
    return list(chosen)


def cohort_labels(name: str, spec: Mapping) -> LabelMap | None:
    """The label map of config entry ``cohorts.NAME`` (a preset name or a mapping), None for contours.

    Raises:
        ValueError: one line naming ``cohorts.NAME.labels``: absent where the kind needs it, an unknown
            preset, or an incomplete mapping.
    """
    given = spec.get("labels")
    kind = "synthetic" if "synthetic" in spec else spec.get("type", "masks")
    if given is None:
        if kind in LABELLED_KINDS:
            raise ValueError(f"cohorts.{name}.labels is missing: give a preset ({', '.join(LABEL_PRESETS)}) or "
                             "{lv_blood_pool: N, lv_myocardium: N, rv_blood_pool: N}")
        return None
    try:
        return LabelMap.preset(given) if isinstance(given, str) else LabelMap.from_mapping(dict(given))
    except ValueError as err:
        raise ValueError(f"cohorts.{name}.labels in the config: {err}") from None


def load_cohorts(config: dict, results: str = "results") -> dict[str, Cohort]:
    """All cohorts of ``config`` (restricted to ``config['cohorts_only']`` when that list is non-empty)."""
    seed = int(config.get("seed", 0))
    chosen = selected_cohorts(config)
    cohorts = {}
    for name in chosen:
        spec = config["cohorts"][name]
        labels = cohort_labels(name, spec)
        if "synthetic" in spec:
            table = synthetic_table(name, spec["synthetic"], seed, results)
            cohorts[name] = Cohort(name, labels, table, "synthetic", dict(spec["synthetic"]))
        else:
            split = spec.get("split", {"train": 0.6, "val": 0.2, "test": 0.2})
            kind = spec.get("type", "masks")
            cohorts[name] = Cohort(name, labels, read_sheet(spec["sheet"], split, seed, kind), kind)
    return cohorts


#: Columns of a cycle sheet (``cycle.sheets``): one row per subject and frame of a contour series.
CYCLE_COLUMNS: tuple[str, ...] = ("subject", "frame", "gp", "slices")


def read_cycle_sheet(path: str | Path) -> pd.DataFrame:
    """Read and check a cycle sheet (TSV ``subject, frame, gp, slices``): ``frame`` an integer time index (any
    row order; sorted by subject and frame on return), paths relative to the sheet's folder unless absolute,
    at least two frames per subject, no (subject, frame) twice."""
    path = Path(path)
    if not path.exists():
        raise InputError(path, "cycle sheet not found", "fix cycle.sheets in the config")
    sheet = pd.read_csv(path, sep="\t", dtype=str)
    missing = [c for c in CYCLE_COLUMNS if c not in sheet.columns]
    if missing:
        raise InputError(path, f"cycle sheet lacks column(s) {', '.join(missing)}",
                         f"give tab-separated columns {', '.join(CYCLE_COLUMNS)}")
    frames = pd.to_numeric(sheet["frame"], errors="coerce")
    if frames.isna().any() or (frames < 0).any() or (frames % 1 != 0).any():
        bad = sheet.loc[frames.isna() | (frames < 0) | (frames % 1 != 0), "frame"].iloc[0]
        raise InputError(path, f"frame {bad!r} is not a non-negative integer", "number the frames 0, 1, 2, ...")
    sheet["frame"] = frames.astype(int)
    duplicated = sheet.duplicated(["subject", "frame"])
    if duplicated.any():
        first = sheet[duplicated].iloc[0]
        raise InputError(path, f"subject {first['subject']} frame {first['frame']} is listed twice",
                         "keep one row per subject and frame")
    counts = sheet.groupby("subject")["frame"].size()
    if (counts < 2).any():
        raise InputError(path, f"subject {counts[counts < 2].index[0]} has one frame", "list every frame of its cycle")
    for column in ("gp", "slices"):
        sheet[column] = [m if Path(m).is_absolute() else str((path.parent / m).resolve()) for m in sheet[column]]
    return sheet.loc[:, list(CYCLE_COLUMNS)].sort_values(["subject", "frame"]).reset_index(drop=True)
