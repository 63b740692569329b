"""The all-cohorts atlas (``results/atlas/``): each cohort, or one clinical group of it, stacked and overlaid, and
``summary.md``, every cohort's indices against a reference cohort.

A cohort enters as its ``parameters.csv`` (and, when one group stands for it, its generator truths, whose
``group`` picks the subjects) and the reconstruction folder of every (subject, phase). Per subject:

- LV (from the parameter functions, :func:`ndm.atlas.summary.subject_indices`): mid-ventricular endocardial
  radius at ED and ES, its contraction ES/ED, mid wall thickness, primitive EDV and EF.
- RV shape (parameter functions at the RV's mid row, :func:`ndm.atlas.summary.long_axis_rows` on the RV's u):
  free-wall a1', septal |a1'_septal|, a2' at ED; the septal ratio |a1'_septal| / a1' (the crescent: 0 a flat
  septum, 1 a circle); RV length a3'(u_max) - a3'(u_min) at ED; the contraction ES/ED of (a1' + a2') / 2.
- Volumes of the meshes (:func:`ndm.evaluate.clinical.mesh_volumes`, capped): LV and RV EDV, ESV, EF, LV mass,
  LV sphericity at ED (:func:`ndm.evaluate.clinical.indices_from_volumes`) and the ratio RV EDV / LV EDV.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Sequence

import pandas as pd

from ndm.atlas.aggregate import atlas_table, stack_cohorts, subject_groups, write_csv
from ndm.atlas.plots import fig8_cohorts
from ndm.atlas.summary import GROUP_INDICES, group_lines, long_axis_rows, read_truth, subject_indices
from ndm.evaluate.clinical import indices_from_volumes, mesh_volumes
from ndm.io.atomic import write_text

log = logging.getLogger(__name__)

#: Per-subject indices of the comparison: column -> description (units).
COMPARE_INDICES: dict[str, str] = {
    **{c: d for c, d in GROUP_INDICES.items() if not c.startswith("truth_")},
    "lv_edv_ml": "LV EDV (mL, mesh)",
    "lv_ef_pct": "LV EF (%, mesh)",
    "lv_mass_g": "LV mass (g, mesh)",
    "lv_sphericity_ed": "LV sphericity ED (mesh)",
    "rv_edv_ml": "RV EDV (mL, mesh)",
    "rv_esv_ml": "RV ESV (mL, mesh)",
    "rv_ef_pct": "RV EF (%, mesh)",
    "rv_lv_edv_ratio": "RV/LV EDV ratio",
    "rv_a1_mid_ed_mm": "RV mid free-wall a1' ED (mm)",
    "rv_septal_mid_ed_mm": "RV mid septal a1' ED (mm)",
    "rv_a2_mid_ed_mm": "RV mid a2' ED (mm)",
    "rv_septal_ratio": "RV septal/free-wall a1' ratio ED",
    "rv_length_ed_mm": "RV length a3' ED (mm)",
    "rv_contraction_mid": "RV mid contraction ES/ED",
}

#: The summary's sections: heading -> its columns of :data:`COMPARE_INDICES`.
SECTIONS: dict[str, tuple[str, ...]] = {
    "LV radius, wall and contraction (parameter functions)": tuple(c for c in GROUP_INDICES
                                                                   if not c.startswith("truth_")),
    "RV size and shape (parameter functions)": ("rv_a1_mid_ed_mm", "rv_septal_mid_ed_mm", "rv_a2_mid_ed_mm",
                                                "rv_septal_ratio", "rv_length_ed_mm", "rv_contraction_mid"),
    "Volumes of the capped meshes": ("lv_edv_ml", "lv_ef_pct", "lv_mass_g", "lv_sphericity_ed", "rv_edv_ml",
                                     "rv_esv_ml", "rv_ef_pct", "rv_lv_edv_ratio"),
}


@dataclass(frozen=True)
class CohortAtlas:
    """One cohort's input to the all-cohorts atlas.

    Attributes:
        name: the cohort.
        parameters: its ``parameters.csv``.
        recon_dirs: (subject, phase) -> the reconstruction folder of its atlas method (meshes in mm).
        group: the one clinical group that stands for the cohort (None: every atlas subject).
        truths: its generator truth JSONs (synthetic cohorts; they give each subject's group).
    """

    name: str
    parameters: str | Path
    recon_dirs: Mapping[tuple[str, str], str | Path] = field(default_factory=dict)
    group: str | None = None
    truths: Sequence[str | Path] = ()

    @property
    def label(self) -> str:
        """``cohort`` or ``cohort: group``."""
        return f"{self.name}: {self.group}" if self.group else self.name

    def long(self) -> pd.DataFrame:
        """The cohort's ``parameters.csv``, restricted to ``group``'s subjects; a one-line error if none is left."""
        long = pd.read_csv(self.parameters, dtype={"subject": str})
        if self.group is None:
            return long
        subjects = long["subject"].unique()
        groups = subject_groups(read_truth(self.truths, subjects), subjects, self.name)
        keep = [s for s, g in groups.items() if g == self.group]
        if not keep:
            raise ValueError(f"atlas.groups.{self.name}: cohort {self.name} has no subject of group "
                             f"'{self.group}' (groups: {', '.join(sorted(set(groups.values())))})")
        return long[long["subject"].isin(keep)].reset_index(drop=True)


def rv_indices(long: pd.DataFrame) -> pd.DataFrame:
    """One row per subject: the RV shape indices of :data:`COMPARE_INDICES` (``rv_*`` from the parameters)."""
    rv = long[long["surface"] == "rv"]
    columns = ["rv_a1_mid_ed_mm", "rv_septal_mid_ed_mm", "rv_a2_mid_ed_mm", "rv_septal_ratio", "rv_length_ed_mm",
               "rv_contraction_mid"]
    subjects = pd.Index(sorted(long["subject"].astype(str).unique()), name="subject")
    out = pd.DataFrame(index=subjects, columns=columns, dtype=float)
    if rv.empty:
        return out
    mid = long_axis_rows(rv["u"])["mid"]
    wide = rv[rv["u"] == mid].pivot_table(index=["subject", "phase"], columns="parameter", values="value",
                                          aggfunc="first")
    wide.index = wide.index.set_levels(wide.index.levels[0].astype(str), level=0)
    radius = (wide["a1p"] + wide["a2p"]) / 2
    if "ED" in wide.index.get_level_values("phase"):
        ed = wide.xs("ED", level="phase")
        out["rv_a1_mid_ed_mm"], out["rv_septal_mid_ed_mm"] = ed["a1p"], ed["a1p_septal"].abs()
        out["rv_a2_mid_ed_mm"] = ed["a2p"]
        out["rv_septal_ratio"] = ed["a1p_septal"].abs() / ed["a1p"]
        a3 = rv[(rv["parameter"] == "a3p") & (rv["phase"] == "ED")].assign(subject=lambda f: f["subject"].astype(str))
        out["rv_length_ed_mm"] = a3.groupby("subject")["value"].agg(lambda v: float(v.max() - v.min()))
        if "ES" in wide.index.get_level_values("phase"):
            out["rv_contraction_mid"] = radius.xs("ES", level="phase") / radius.xs("ED", level="phase")
    return out


def mesh_indices(recon_dirs: Mapping[tuple[str, str], str | Path]) -> pd.DataFrame:
    """One row per subject: the clinical indices of its capped meshes (ED and ES folders), and RV/LV EDV."""
    subjects = sorted({s for s, _ in recon_dirs})
    rows = {}
    for subject in subjects:
        volumes = {p: mesh_volumes(recon_dirs[(subject, p)]) for p in ("ED", "ES") if (subject, p) in recon_dirs}
        rows[subject] = indices_from_volumes(volumes.get("ED"), volumes.get("ES"))
    out = pd.DataFrame.from_dict(rows, orient="index")
    out.index = out.index.astype(str).rename("subject")
    if len(out):
        out["rv_lv_edv_ratio"] = out["rv_edv_ml"] / out["lv_edv_ml"]
    return out


def cohort_indices(long: pd.DataFrame, recon_dirs: Mapping[tuple[str, str], str | Path]) -> pd.DataFrame:
    """One row per subject of ``long``: every column of :data:`COMPARE_INDICES` (NaN where it cannot be had)."""
    subjects = set(long["subject"].astype(str))
    dirs = {k: v for k, v in recon_dirs.items() if str(k[0]) in subjects}
    out = subject_indices(long).join(rv_indices(long)).join(mesh_indices(dirs)) if dirs else \
        subject_indices(long).join(rv_indices(long))
    return out.reindex(columns=list(COMPARE_INDICES))


def comparison_markdown(indices: Mapping[str, pd.DataFrame], reference: str) -> str:
    """``results/atlas/summary.md``: every cohort's indices (mean ± SD) and its differences from ``reference``."""
    stacked = pd.concat({label: table for label, table in indices.items()}, names=["cohort", "subject"])
    keys = [f"{c}/{s}" for c, s in stacked.index]
    groups = dict(zip(keys, stacked.index.get_level_values("cohort")))
    table = stacked.set_axis(pd.Index(keys, name="subject"))
    lines = ["# Atlas of all cohorts", "",
             f"Every cohort (or the one clinical group that stands for it) against `{reference}`. Parameter "
             "functions of each cohort's atlas method; LV indices at the endocardium's mid row, RV shape at the "
             "RV's mid row; volumes of the capped meshes (see ndm/atlas/compare.py for every definition)."]
    for heading, columns in SECTIONS.items():
        described = {c: COMPARE_INDICES[c] for c in columns}
        lines += group_lines(table, groups, reference, described, heading=heading, what="cohort")
    return "\n".join(lines) + "\n"


def write_comparison(cohorts: Sequence[CohortAtlas], reference: str | None, atlas_csv: str | Path,
                     figure_png: str | Path, summary_md: str | Path) -> pd.DataFrame:
    """Write the all-cohorts ``atlas.csv`` (with a ``cohort`` column: the cohort or ``cohort: group``), the
    overlaid Fig. 8 and ``summary.md``, the reference cohort first; ``reference`` is a cohort name (default: the
    first). Returns the per-subject indices, stacked."""
    if not cohorts:
        raise ValueError("the all-cohorts atlas needs at least one cohort")
    names = {c.name: c.label for c in cohorts}
    reference = reference or cohorts[0].name
    if reference not in names:
        raise ValueError(f"atlas.reference '{reference}' is not a configured cohort ({', '.join(names)})")
    cohorts = sorted(cohorts, key=lambda c: c.name != reference)  # the reference first, the rest in order
    longs = {c.label: c.long() for c in cohorts}
    stacked = stack_cohorts({label: atlas_table(long) for label, long in longs.items()})
    write_csv(atlas_csv, stacked)
    fig8_cohorts(stacked, figure_png)
    indices = {c.label: cohort_indices(longs[c.label], c.recon_dirs) for c in cohorts}
    write_text(summary_md, comparison_markdown(indices, names[reference]))
    log.info("cohorts %s against %s", list(longs), names[reference])
    return pd.concat(indices, names=["cohort", "subject"])
