"""``summary.md`` of a cohort's atlas: size, LV radii along the long axis, contraction, bending, (for
synthetic cohorts) the generator's truth next to them, and, for a cohort of several clinical groups, every
group's indices and its differences from the normal group.

Definitions (all from ``parameters.csv``, so they follow the atlas exactly):

- LV endocardial radius r(u) = (a1'(u) + a2'(u)) / 2 per subject, then mean +- SD over subjects.
- Long-axis rows: s(u) = (sin u - sin u_min) / (sin u_max - sin u_min) is the normalised long-axis position
  (0 apex, 1 base) of a primitive with constant a3; the apical, mid and basal rows are the u-rows nearest
  s = 0.25, 0.5 and 1 (the basal cut). The exact u of each is printed.
- Contraction ratio: ES / ED of r(u) per subject (and the per-parameter ratios of ``contraction.csv``).
- Bending range: max - min over u of the mean e_xo(u) and e_yo(u) (mm).
- Primitive cavity volume: V = integral of pi a1'(u) a2'(u) dz along z = a3'(u) (trapezoid over u-rows,
  mL); it ignores the local NODE deformation (the offsets move ellipses without changing their area).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Iterable

import numpy as np
import pandas as pd

from ndm.anatomy import PHASES
from ndm.atlas.aggregate import subject_groups
from ndm.io.atomic import write_text

POSITIONS: tuple[tuple[str, float], ...] = (("apical", 0.25), ("mid", 0.5), ("basal", 1.0))


def long_axis_rows(u: Iterable[float]) -> dict[str, float]:
    """name -> the u-row (rad) nearest each normalised long-axis position of ``POSITIONS``."""
    u = np.unique(np.asarray(list(u), float))
    s = (np.sin(u) - np.sin(u.min())) / (np.sin(u.max()) - np.sin(u.min()))
    return {name: float(u[np.argmin(np.abs(s - target))]) for name, target in POSITIONS}


def _wide(long: pd.DataFrame, surface: str, parameters: list[str]) -> pd.DataFrame:
    rows = long[(long["surface"] == surface) & long["parameter"].isin(parameters)]
    return rows.pivot_table(index=["subject", "phase", "u"], columns="parameter", values="value",
                            aggfunc="first").reset_index()


def lv_radius(long: pd.DataFrame) -> pd.DataFrame:
    """subject, phase, u, r = (a1' + a2') / 2 of the LV endocardium (mm)."""
    wide = _wide(long, "lv_endo", ["a1p", "a2p"])
    return wide.assign(r=(wide["a1p"] + wide["a2p"]) / 2).loc[:, ["subject", "phase", "u", "r"]]


def cavity_volumes(long: pd.DataFrame) -> pd.DataFrame:
    """subject, phase, volume_ml of the LV endocardial primitive (pi a1' a2' integrated along a3')."""
    wide = _wide(long, "lv_endo", ["a1p", "a2p", "a3p"])
    out = []
    for (subject, phase), rows in wide.groupby(["subject", "phase"], sort=False):
        rows = rows.sort_values("u")
        area = np.pi * np.abs(rows["a1p"].to_numpy(float) * rows["a2p"].to_numpy(float))
        z = rows["a3p"].to_numpy(float)
        volume = float(np.sum(0.5 * (area[1:] + area[:-1]) * np.abs(np.diff(z)))) / 1000.0
        out.append({"subject": subject, "phase": phase, "volume_ml": volume})
    return pd.DataFrame(out, columns=["subject", "phase", "volume_ml"])


def _ms(values: Iterable[float], digits: int = 1) -> str:
    x = np.asarray([v for v in values if v is not None and np.isfinite(v)], float)
    if len(x) == 0:
        return "n/a"
    sd = float(x.std(ddof=1)) if len(x) > 1 else 0.0
    return f"{x.mean():.{digits}f} ± {sd:.{digits}f}"


def read_truth(paths: Iterable[str | Path], subjects: Iterable[str] | None = None) -> list[dict]:
    """The generator's truth JSONs (restricted to ``subjects`` when given)."""
    keep = set(subjects) if subjects is not None else None
    truths = [json.loads(Path(p).read_text()) for p in paths]
    return [t for t in truths if keep is None or t.get("subject") in keep]


def _truth_values(truths: list[dict], *keys: str) -> list[float]:
    out = []
    for t in truths:
        value = t
        for key in keys:
            value = value.get(key) if isinstance(value, dict) else None
        out.append(float(value) if isinstance(value, (int, float)) else float("nan"))
    return out


def qc_lines(qc: pd.DataFrame | None) -> list[str]:
    """The summary's input-QC section: counts by status and every rejected or warned input with its reason."""
    if qc is None:
        return []
    counts = qc["status"].value_counts()
    lines = ["", "## Input QC", "", ", ".join(f"{counts.get(s, 0)} {s}" for s in ("ok", "warning", "rejected"))
             + " subject-phase input(s); subjects with a rejected input are left out of every stage."]
    flagged = qc[qc["status"] != "ok"]
    if not flagged.empty:
        lines += ["", "| subject | phase | status | reason |", "| --- | --- | --- | --- |"]
        lines += [f"| {r.subject} | {r.phase} | {r.status} | {r.reason} |" for r in flagged.itertuples()]
    return lines


def summary_markdown(long: pd.DataFrame, atlas: pd.DataFrame, contraction: pd.DataFrame, cohort: str,
                     model: str = "", split: str = "all", truths: list[dict] | None = None,
                     qc: pd.DataFrame | None = None) -> str:
    """The text of ``summary.md``: cohort size and QC, LV radius and contraction, bending, volumes vs truth."""
    lines = [f"# Atlas of cohort {cohort}", ""]
    lines.append(f"Model `{model}`, subjects of split `{split}`. Lengths in mm, u in rad (apex -π/2). "
                 "Values are mean ± sample SD over subjects.")
    lines += ["", "## Cohort size", "", "| phase | subjects |", "| --- | --- |"]
    for phase in PHASES:
        lines.append(f"| {phase} | {long.loc[long['phase'] == phase, 'subject'].nunique()} |")
    lines += qc_lines(qc)
    radius = lv_radius(long)
    rows = long_axis_rows(radius["u"]) if len(radius) else {}
    lines += _radius_lines(radius, rows, contraction)
    lines += _bending_lines(atlas)
    lines += _volume_lines(long, radius, rows.get("mid"), truths)
    groups = subject_groups(truths or [], long["subject"].astype(str).unique(), cohort)
    if len(set(groups.values())) > 1:
        lines += group_lines(subject_indices(long, truths), groups)
    return "\n".join(lines) + "\n"


def _radius_lines(radius: pd.DataFrame, rows: dict[str, float], contraction: pd.DataFrame) -> list[str]:
    """The LV endocardial radius and contraction table at the apical, mid and basal rows."""
    per_subject = radius.pivot_table(index=["subject", "u"], columns="phase", values="r", aggfunc="first")
    lines = ["", "## LV endocardial radius r = (a1' + a2') / 2 (mm) and contraction ES/ED", "",
             "Rows nearest the normalised long-axis position s = (sin u - sin u_min)/(sin u_max - sin u_min) "
             "(0 apex, 1 basal cut).", "",
             "| row | u (rad) | u (deg) | r ED | r ES | ratio ES/ED of r | ratio a1' | ratio a2' |",
             "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    endo = contraction[contraction["surface"] == "lv_endo"]
    for name, u in rows.items():
        r = {p: radius.loc[(radius["phase"] == p) & (radius["u"] == u), "r"] for p in PHASES}
        ratio = []
        if {"ED", "ES"} <= set(per_subject.columns):
            at = per_subject.xs(u, level="u").dropna()
            ratio = (at["ES"] / at["ED"]).replace([np.inf, -np.inf], np.nan).dropna()
        c = {p: endo[(endo["parameter"] == p) & (endo["u"] == u)] for p in ("a1p", "a2p")}
        cs = {p: (f"{float(c[p]['mean'].iloc[0]):.3f} ± {float(c[p]['sd'].iloc[0]):.3f}" if len(c[p]) else "n/a")
              for p in c}
        lines.append(f"| {name} | {u:.4f} | {math.degrees(u):.1f} | {_ms(r['ED'])} | {_ms(r['ES'])} | "
                     f"{_ms(ratio, 3)} | {cs['a1p']} | {cs['a2p']} |")
    if len(endo):
        core = endo[endo["u"] > min(rows.values(), default=-np.inf) - 1e-12] if rows else endo
        lines += ["", f"Mean contraction ratio of the LV endocardial radii over the rows from the apical row to "
                  f"the base: a1' {core.loc[core['parameter'] == 'a1p', 'mean'].mean():.3f}, "
                  f"a2' {core.loc[core['parameter'] == 'a2p', 'mean'].mean():.3f}."]
    return lines


def _bending_lines(atlas: pd.DataFrame) -> list[str]:
    """Range over u of the mean axis offsets, per surface and phase."""
    lines = ["", "## Bending range (max - min over u of the mean offset, mm)", "",
             "| surface | phase | e_xo range | e_yo range |", "| --- | --- | --- | --- |"]
    for (surface, phase), group in atlas[atlas["parameter"].isin(["exo", "eyo"])].groupby(
            ["surface", "phase"], sort=False):
        rng = {p: np.ptp(group.loc[group["parameter"] == p, "mean"].to_numpy(float)) for p in ("exo", "eyo")}
        lines.append(f"| {surface} | {phase} | {rng['exo']:.2f} | {rng['eyo']:.2f} |")
    return lines


def _volume_lines(long: pd.DataFrame, radius: pd.DataFrame, mid: float | None,
                  truths: list[dict] | None) -> list[str]:
    """Primitive cavity volumes, EF and (synthetic cohorts) the generator's truth beside them."""
    volumes = cavity_volumes(long)
    vol = {p: volumes.loc[volumes["phase"] == p].set_index("subject")["volume_ml"] for p in PHASES}
    both = vol["ED"].index.intersection(vol["ES"].index)
    ef = 100.0 * (1.0 - vol["ES"][both] / vol["ED"][both])
    lines = ["", "## Atlas against the generator's truth" if truths else "## LV cavity of the primitive", "",
             "| quantity | atlas (NDM primitive) | generator truth |" if truths else "| quantity | atlas |",
             "| --- | --- | --- |" if truths else "| --- | --- |"]
    t = truths or []

    def row(name: str, atlas_value: str, truth_value: str) -> None:
        lines.append(f"| {name} | {atlas_value} | {truth_value} |" if truths else f"| {name} | {atlas_value} |")

    for phase in PHASES:
        r_mid = radius.loc[(radius["phase"] == phase) & (radius["u"] == mid), "r"] if mid is not None else []
        row(f"LV mid-ventricular cavity radius {phase} (mm; truth: generator radius R)", _ms(r_mid),
            _ms(_truth_values(t, "parameters", "phases", phase, "radius")))
    row("LV EDV (mL; truth: measured voxel count)", _ms(vol["ED"]),
        _ms(_truth_values(t, "phases", "ED", "lv_blood_pool_ml")))
    row("LV ESV (mL)", _ms(vol["ES"]), _ms(_truth_values(t, "phases", "ES", "lv_blood_pool_ml")))
    row("LV EF (%)", _ms(ef), _ms(_truth_values(t, "lvef_pct")))
    if not truths:
        return lines + ["", "Not a synthetic cohort: no generator truth."]
    for phase in PHASES:
        row(f"apex-to-base length {phase} (mm; atlas: a3'(u_max) - a3'(u_min) of the LV epicardium)",
            _ms(_epi_length(long, phase)), _ms(_truth_values(t, "phases", phase, "apex_base_length_mm")))
    row("mid-ventricular wall thickness ED (mm; atlas, approx.: r_epi - r_endo at the same mid u)",
        _ms(_wall(long, "ED", mid)), _ms(_truth_values(t, "phases", "ED", "wall_thickness_mm")))
    row("mid-ventricular wall thickness ES (mm)", _ms(_wall(long, "ES", mid)),
        _ms(_truth_values(t, "phases", "ES", "wall_thickness_mm")))
    row("RV EDV (mL)", "–", _ms(_truth_values(t, "phases", "ED", "rv_blood_pool_ml")))
    row("RV EF (%)", "–", _ms(_truth_values(t, "rvef_pct")))
    populations = sorted({str(x.get("population")) for x in t})
    return lines + ["", f"Generator population(s): {', '.join(populations)}; {len(t)} truth file(s). The primitive "
                    "volume ignores the local flow and the basal lid, so expect it below the measured volume; "
                    "compare cohorts by their differences."]


def _epi_length(long: pd.DataFrame, phase: str) -> list[float]:
    rows = long[(long["surface"] == "lv_epi") & (long["parameter"] == "a3p") & (long["phase"] == phase)]
    return [float(g["value"].max() - g["value"].min()) for _, g in rows.groupby("subject")]


def _wall(long: pd.DataFrame, phase: str, u: float | None) -> pd.Series:
    """subject -> r_epi - r_endo (mm) at the u-row ``u`` of ``phase`` (empty without that row)."""
    if u is None:
        return pd.Series(dtype=float)
    out = []
    for surface in ("lv_endo", "lv_epi"):
        wide = _wide(long, surface, ["a1p", "a2p"])
        wide = wide[(wide["phase"] == phase) & (wide["u"] == u)]
        out.append(wide.set_index("subject").eval("(a1p + a2p) / 2"))
    if out[0].empty or out[1].empty:
        return pd.Series(dtype=float)
    return (out[1] - out[0]).dropna()


#: Per-subject indices of :func:`subject_indices`: column -> description (units) for the group table.
GROUP_INDICES: dict[str, str] = {
    "r_mid_ed_mm": "LV mid radius ED (mm)",
    "r_mid_es_mm": "LV mid radius ES (mm)",
    "contraction_mid": "contraction ES/ED of the mid radius",
    "wall_mid_ed_mm": "mid wall thickness ED (mm)",
    "primitive_edv_ml": "primitive LV EDV (mL)",
    "primitive_ef_pct": "primitive LV EF (%)",
    "truth_lv_edv_ml": "truth LV EDV (mL)",
    "truth_lv_ef_pct": "truth LV EF (%)",
    "truth_rv_edv_ml": "truth RV EDV (mL)",
}


def subject_indices(long: pd.DataFrame, truths: list[dict] | None = None) -> pd.DataFrame:
    """One row per subject of the atlas: the :data:`GROUP_INDICES` columns (NaN where a phase or the truth is
    missing). The mid row is :func:`long_axis_rows`' ``mid`` of the LV endocardium."""
    radius = lv_radius(long)
    subjects = pd.Index(sorted(long["subject"].astype(str).unique()), name="subject")
    out = pd.DataFrame(index=subjects, columns=list(GROUP_INDICES), dtype=float)
    if len(radius):
        mid = long_axis_rows(radius["u"])["mid"]
        at_mid = radius[radius["u"] == mid].assign(subject=lambda f: f["subject"].astype(str))
        r = at_mid.pivot_table(index="subject", columns="phase", values="r", aggfunc="first")
        for phase, column in (("ED", "r_mid_ed_mm"), ("ES", "r_mid_es_mm")):
            if phase in r:
                out[column] = r[phase]
        out["contraction_mid"] = out["r_mid_es_mm"] / out["r_mid_ed_mm"]
        wall = _wall(long, "ED", mid)
        out["wall_mid_ed_mm"] = wall.set_axis(wall.index.astype(str))
    volumes = cavity_volumes(long).assign(subject=lambda f: f["subject"].astype(str))
    vol = volumes.pivot_table(index="subject", columns="phase", values="volume_ml", aggfunc="first")
    if "ED" in vol:
        out["primitive_edv_ml"] = vol["ED"]
        if "ES" in vol:
            out["primitive_ef_pct"] = 100.0 * (1.0 - vol["ES"] / vol["ED"])
    for t in truths or []:
        subject = str(t.get("subject"))
        if subject in out.index:
            out.loc[subject, "truth_lv_edv_ml"] = _truth_values([t], "phases", "ED", "lv_blood_pool_ml")[0]
            out.loc[subject, "truth_lv_ef_pct"] = _truth_values([t], "lvef_pct")[0]
            out.loc[subject, "truth_rv_edv_ml"] = _truth_values([t], "phases", "ED", "rv_blood_pool_ml")[0]
    return out


def group_lines(indices: pd.DataFrame, groups: dict[str, str], reference: str = "normal") -> list[str]:
    """The summary's group section: mean ± SD of every index per group, then each group minus ``reference``
    (difference of the group means, and that difference in % of the reference mean)."""
    labels = indices.index.map(lambda s: groups.get(str(s), "unknown"))
    names = ([reference] if reference in set(labels) else []) + sorted(set(labels) - {reference})
    columns = [c for c in GROUP_INDICES if indices[c].notna().any()]
    lines = ["", "## Groups", "", "Per clinical group (the generator's `group` of each subject): mean ± SD over "
             "the group's subjects.", "",
             "| group | n | " + " | ".join(GROUP_INDICES[c] for c in columns) + " |",
             "| --- | --- | " + " | ".join("---" for _ in columns) + " |"]
    for name in names:
        rows = indices[labels == name]
        digits = {c: 3 if c == "contraction_mid" else 1 for c in columns}
        lines.append(f"| {name} | {len(rows)} | " + " | ".join(_ms(rows[c], digits[c]) for c in columns) + " |")
    if reference not in names or len(names) < 2:
        return lines
    base = indices[labels == reference][columns].mean()
    lines += ["", f"Differences against `{reference}` (group mean minus {reference} mean; in brackets, % of the "
              f"{reference} mean):", ""]
    for name in names[1:]:
        diff = indices[labels == name][columns].mean() - base
        parts = [f"{GROUP_INDICES[c]} {diff[c]:+.{3 if c == 'contraction_mid' else 1}f} "
                 f"({100.0 * diff[c] / base[c]:+.0f} %)" for c in columns if np.isfinite(diff[c]) and base[c]]
        lines.append(f"- **{name}**: " + "; ".join(parts) + ".")
    return lines


def write_summary(parameters_csv: str | Path, atlas_csv: str | Path, contraction_csv: str | Path,
                  out_md: str | Path, cohort: str, model: str = "", split: str = "all",
                  truth_jsons: Iterable[str | Path] = (), qc_csv: str | Path | None = None) -> str:
    """Read the cohort's atlas tables (truth JSONs and the input-QC table, if any) and write ``summary.md``
    atomically."""
    long = pd.read_csv(parameters_csv, dtype={"subject": str})
    truth_jsons = list(truth_jsons)
    truths = read_truth(truth_jsons, long["subject"].astype(str).unique()) if truth_jsons else None
    qc = pd.read_csv(qc_csv, dtype={"subject": str}).fillna("") if qc_csv else None
    text = summary_markdown(long, pd.read_csv(atlas_csv), pd.read_csv(contraction_csv), cohort, model, split,
                            truths, qc)
    write_text(out_md, text)
    return text
