"""Population statistics of the NDM parameter functions (the atlas of the paper's Fig. 8).

Input: one ``params.csv`` per subject and phase as written by :func:`ndm.reconstruct.write_reconstruction`
(columns surface, u_index, u, a0_mm, a1, a2, a3, a1_septal, exo_mm, eyo_mm, pose, ...).

From each u-row the derived length functions (mm) are recomputed from the primitive's own parameters:

    a1p(u) = a0 a1(u) cos u,   a2p(u) = a0 a2(u) cos u,   a3p(u) = a0 a3(u) sin u,
    a1p_septal(u) = a0 a1_septal(u) cos u  (RV only),   exo(u), eyo(u)  (axis offsets, mm)

and collected in a long table (``parameters.csv``: subject, phase, surface, parameter, u, value). The atlas
(``atlas.csv``: phase, surface, parameter, u, mean, sd, n) groups that table by (phase, surface, parameter, u):
mean, sample SD (ddof = 1; 0 when n = 1) and n. The contraction profile (``contraction.csv``: surface,
parameter, u, mean, sd, n) is the per-subject ratio ES/ED of the radii a1p and a2p (and a1p_septal for the
RV), then mean, SD and n per u.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Iterable, Mapping

import numpy as np
import pandas as pd

from ndm.anatomy import PHASES, SURFACES
from ndm.checks import require_columns
from ndm.errors import InputError
from ndm.io.atomic import atomic_path

log = logging.getLogger(__name__)

LENGTHS: tuple[str, ...] = ("a1p", "a2p", "a3p", "exo", "eyo")
"""Parameters of every surface, in plotting order."""
RV_EXTRA: tuple[str, ...] = ("a1p_septal",)
"""Parameters of the RV only."""
RADII: tuple[str, ...] = ("a1p", "a2p", "a1p_septal")
"""Parameters that are radii (ES/ED contraction ratios)."""
LONG_COLUMNS: tuple[str, ...] = ("subject", "phase", "surface", "parameter", "u", "value")
ATLAS_COLUMNS: tuple[str, ...] = ("phase", "surface", "parameter", "u", "mean", "sd", "n")
CONTRACTION_COLUMNS: tuple[str, ...] = ("surface", "parameter", "u", "mean", "sd", "n")
REQUIRED: tuple[str, ...] = ("surface", "u", "a0_mm", "a1", "a2", "a3", "exo_mm", "eyo_mm")


def parameters_of(surface: str) -> tuple[str, ...]:
    """The atlas parameters of one surface (the RV adds ``a1p_septal``)."""
    return LENGTHS + RV_EXTRA if surface == "rv" else LENGTHS


def read_params(path: str | Path) -> pd.DataFrame:
    """Read one ``params.csv``; raises ``InputError`` naming the file when columns are missing."""
    path = Path(path)
    if not path.exists():
        raise InputError(path, "parameter table not found", "run the reconstruct rule for this subject first")
    table = pd.read_csv(path)
    require_columns(table, REQUIRED, path, "parameter table", "rewrite it with ndm.reconstruct (ndm reconstruct)")
    unknown = sorted(set(table["surface"]) - set(SURFACES))
    if unknown:
        raise InputError(path, f"unknown surface(s) {unknown}", f"use {', '.join(SURFACES)}")
    return table


def derived_lengths(table: pd.DataFrame) -> pd.DataFrame:
    """Long table (surface, parameter, u, value) of one subject and phase: the derived lengths in mm."""
    u = table["u"].to_numpy(float)
    a0 = table["a0_mm"].to_numpy(float)
    values = {
        "a1p": a0 * table["a1"].to_numpy(float) * np.cos(u),
        "a2p": a0 * table["a2"].to_numpy(float) * np.cos(u),
        "a3p": a0 * table["a3"].to_numpy(float) * np.sin(u),
        "exo": table["exo_mm"].to_numpy(float),
        "eyo": table["eyo_mm"].to_numpy(float),
    }
    septal = table["a1_septal"].to_numpy(float) if "a1_septal" in table else np.full(len(table), np.nan)
    values["a1p_septal"] = a0 * septal * np.cos(u)
    parts = []
    for surface in SURFACES:
        rows = (table["surface"] == surface).to_numpy()
        if not rows.any():
            continue
        for name in parameters_of(surface):
            parts.append(pd.DataFrame({"surface": surface, "parameter": name, "u": u[rows],
                                       "value": values[name][rows]}))
    return pd.concat(parts, ignore_index=True)


def long_table(params: Mapping[tuple[str, str], str | Path | pd.DataFrame]) -> pd.DataFrame:
    """``parameters.csv``: one row per subject, phase, surface, parameter and u-row.

    ``params`` maps (subject, phase) to a ``params.csv`` path or an already read table.
    """
    if not params:
        raise ValueError("the atlas needs at least one reconstructed subject; none was given")
    parts = []
    for (subject, phase), source in params.items():
        if phase not in PHASES:
            raise ValueError(f"subject {subject}: unknown phase {phase!r}; use {' or '.join(PHASES)}")
        table = source if isinstance(source, pd.DataFrame) else read_params(source)
        part = derived_lengths(table)
        part.insert(0, "phase", phase)
        part.insert(0, "subject", subject)
        parts.append(part)
    out = pd.concat(parts, ignore_index=True).loc[:, list(LONG_COLUMNS)]
    return out.sort_values(["subject", "phase"], kind="stable").reset_index(drop=True)


def _stats(groups: pd.core.groupby.SeriesGroupBy) -> pd.DataFrame:
    stats = groups.agg(mean="mean", sd=lambda x: x.std(ddof=1) if x.count() > 1 else 0.0, n="count")
    stats["n"] = stats["n"].astype(int)
    return stats.reset_index()


def _order(frame: pd.DataFrame, keys: list[str]) -> pd.DataFrame:
    rank = {"phase": {p: i for i, p in enumerate(PHASES)}, "surface": {s: i for i, s in enumerate(SURFACES)},
            "parameter": {p: i for i, p in enumerate(LENGTHS + RV_EXTRA)}}
    sort = frame.assign(**{f"_{k}": frame[k].map(rank[k]) for k in keys if k in rank})
    by = [f"_{k}" if k in rank else k for k in keys]
    return sort.sort_values(by, kind="stable").drop(columns=[c for c in by if c.startswith("_")]).reset_index(drop=True)


def atlas_table(long: pd.DataFrame) -> pd.DataFrame:
    """``atlas.csv``: mean, sample SD (0 for n = 1) and n per phase, surface, parameter and u (NaNs skipped)."""
    keys = ["phase", "surface", "parameter", "u"]
    stats = _stats(long.groupby(keys, sort=False)["value"])
    return _order(stats, keys).loc[:, list(ATLAS_COLUMNS)]


def contraction_ratios(long: pd.DataFrame) -> pd.DataFrame:
    """Per subject, surface, radius parameter and u: ES / ED (subjects with both phases; 0/0 -> NaN)."""
    radii = long[long["parameter"].isin(RADII)]
    wide = radii.pivot_table(index=["subject", "surface", "parameter", "u"], columns="phase", values="value",
                             aggfunc="first")
    if not {"ED", "ES"} <= set(wide.columns):
        return pd.DataFrame(columns=["subject", "surface", "parameter", "u", "ratio"])
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = wide["ES"] / wide["ED"]
    ratio = ratio.replace([np.inf, -np.inf], np.nan).dropna()
    return ratio.rename("ratio").reset_index()


def contraction_table(long: pd.DataFrame) -> pd.DataFrame:
    """``contraction.csv``: mean, sample SD and n of the ES/ED radius ratios per surface, parameter and u."""
    ratios = contraction_ratios(long)
    keys = ["surface", "parameter", "u"]
    if ratios.empty:
        return pd.DataFrame(columns=list(CONTRACTION_COLUMNS))
    stats = _stats(ratios.groupby(keys, sort=False)["ratio"])
    return _order(stats, keys).loc[:, list(CONTRACTION_COLUMNS)]


def write_csv(path: str | Path, frame: pd.DataFrame) -> None:
    """Write ``frame`` atomically without index (full float precision: values round-trip exactly)."""
    with atomic_path(path) as tmp:
        frame.to_csv(tmp, index=False)


def aggregate(params: Mapping[tuple[str, str], str | Path | pd.DataFrame], parameters_csv: str | Path,
              atlas_csv: str | Path, contraction_csv: str | Path) -> pd.DataFrame:
    """Write ``parameters.csv``, ``atlas.csv`` and ``contraction.csv`` of one cohort; returns the atlas."""
    long = long_table(params)
    atlas = atlas_table(long)
    contraction = contraction_table(long)
    write_csv(parameters_csv, long)
    write_csv(atlas_csv, atlas)
    write_csv(contraction_csv, contraction)
    n = long.groupby("phase")["subject"].nunique().to_dict()
    log.info("atlas of %s subjects per phase, %d rows", n, len(atlas))
    return atlas


def params_paths(paths: Iterable[str | Path]) -> dict[tuple[str, str], Path]:
    """(subject, phase) -> path for paths ending ``.../{subject}/{phase}/params.csv``."""
    out: dict[tuple[str, str], Path] = {}
    for path in map(Path, paths):
        out[(path.parent.parent.name, path.parent.name)] = path
    return out


def subject_groups(truths: Iterable[Mapping], subjects: Iterable[str], default: str) -> dict[str, str]:
    """subject -> clinical group: the ``group`` of each subject's generator truth, ``default`` for the rest.

    ``truths`` are the synthetic generator's truth dicts (keys ``subject`` and ``group``); a sheet or contour
    cohort has none, so all of its ``subjects`` fall in one group named ``default`` (e.g. the cohort's name).
    """
    known = {str(t["subject"]): str(t.get("group") or default) for t in truths if "subject" in t}
    return {str(s): known.get(str(s), default) for s in subjects}


def group_atlases(long: pd.DataFrame, groups: Mapping[str, str],
                  order: Iterable[str] = ()) -> dict[str, pd.DataFrame]:
    """group -> ``atlas.csv`` of that group's subjects (same columns as :func:`atlas_table`).

    Args:
        long: ``parameters.csv`` of one cohort (:data:`LONG_COLUMNS`).
        groups: subject -> group name; a subject of ``long`` without a group is an error.
        order: groups to put first, in this order (e.g. ``normal`` before the pathologies); the rest follow
            sorted by name.
    """
    subjects = long["subject"].astype(str)
    missing = sorted(set(subjects) - set(groups))
    if missing:
        raise ValueError(f"no group for subject(s) {missing[:5]}; give every subject of the atlas a group")
    labels = subjects.map(groups)
    present = set(labels)
    names = [g for g in order if g in present] + sorted(present - set(order))
    return {name: atlas_table(long[labels == name]) for name in names}


def stack_cohorts(atlases: Mapping[str, str | Path | pd.DataFrame]) -> pd.DataFrame:
    """All cohorts' ``atlas.csv`` stacked, with a leading ``cohort`` column."""
    parts = []
    for cohort, source in atlases.items():
        table = source if isinstance(source, pd.DataFrame) else pd.read_csv(source)
        parts.append(table.loc[:, list(ATLAS_COLUMNS)].assign(cohort=cohort))
    stacked = pd.concat(parts, ignore_index=True)
    return stacked.loc[:, ["cohort", *ATLAS_COLUMNS]]
