"""Paper-style tables from the per-subject evaluation tables: CSV aggregates and Markdown renderings.

Aggregation rule (every table): the ``mean`` surface of a subject (and phase) is the mean of its three
surfaces' values; the table value is the mean over the evaluation subjects, ``_sd`` the sample standard
deviation over them (``ddof = 1``; NaN with a single subject). NaN entries (e.g. a registration without
vertex correspondence) are skipped.
"""

from __future__ import annotations

import math

import pandas as pd

from ndm.anatomy import PHASES, SURFACES
from ndm.evaluate.clinical import INDICES, VOLUMES, clinical_summary, clinical_table
from ndm.evaluate.registration import REGISTRATION_METRICS
from ndm.evaluate.subject import (METRIC_KEYS, METRICS, REGISTRATION_KEYS, VOLUME_KEYS, read_tables,
                                  truth_volumes)
from ndm.io.atomic import atomic_path, write_text

SURFACE_ROWS: tuple[str, ...] = (*SURFACES, "mean")
#: The paper's NDM numbers (UK Digital Heart, 231 test subjects), for a reference row only.
PAPER_LABEL = "paper NDM (UK Digital Heart, 231 test subjects), not comparable data"
PAPER_RECONSTRUCTION = {"ED": {"cd_mm": 2.73, "emd_mm": 5.80, "p2f_mm": 1.17},
                        "ES": {"cd_mm": 1.91, "emd_mm": 4.07, "p2f_mm": 0.873}}
PAPER_REGISTRATION = {"cd_mm": 1.94}
HEADERS = {"cd_mm": "CD (mm)", "emd_mm": "EMD (mm)", "emd_1000_mm": "EMD, 1,000 points (mm)", "p2f_mm": "P2F (mm)",
           "nc": "NC", "enf": "ENF", "si": "SI",
           "hd95_mm": "HD95 (mm)", "cd_floor_mm": "CD floor (mm)", "s2s_mean_mm": "surface dist. mean (mm)",
           "s2s_p95_mm": "surface dist. p95 (mm)", "cd_paper_mm2": "CD paper conv. (mm²)"}
INDEX_HEADERS = {"lv_edv_ml": "LV EDV (mL)", "lv_esv_ml": "LV ESV (mL)", "lv_ef_pct": "LV EF (%)",
                 "lv_mass_g": "LV mass (g)", "rv_edv_ml": "RV EDV (mL)", "rv_esv_ml": "RV ESV (mL)",
                 "rv_ef_pct": "RV EF (%)", "lv_sv_ml": "LV SV (mL)", "rv_sv_ml": "RV SV (mL)",
                 "lv_sphericity_ed": "LV sphericity ED", "lv_sphericity_es": "LV sphericity ES"}
#: Decimals of each index's mean ± SD in the Markdown table (1 unless listed: the unitless sphericity gets 2).
INDEX_DIGITS = {"lv_sphericity_ed": 2, "lv_sphericity_es": 2}


# ----------------------------------------------------------------------------------------------------
# aggregation
# ----------------------------------------------------------------------------------------------------
def _with_mean_surface(table: pd.DataFrame, keys: list[str], values: list[str]) -> pd.DataFrame:
    """Append, per ``keys`` group (one subject), a ``surface = "mean"`` row averaging its surfaces."""
    per = table[table["surface"].isin(SURFACES)]
    if per.empty:
        return table.iloc[0:0]
    mean = per.groupby(keys, sort=False, dropna=False)[values].mean().reset_index()
    mean["surface"] = "mean"
    return pd.concat([per, mean], ignore_index=True)


def _aggregate(table: pd.DataFrame, subject_keys: list[str], group_keys: list[str], values: list[str],
               order: dict[str, list]) -> pd.DataFrame:
    columns = [*group_keys, *values, *[f"{v}_sd" for v in values]]
    if table.empty:
        return pd.DataFrame(columns=columns)
    table = _with_mean_surface(table, subject_keys, values)
    grouped = table.groupby(group_keys, sort=False)[values]
    out = grouped.mean().join(grouped.std(ddof=1).add_suffix("_sd")).reset_index()
    for key, levels in order.items():
        seen = [x for x in levels if x in set(out[key])] + [x for x in pd.unique(out[key]) if x not in levels]
        out[key] = pd.Categorical(out[key], categories=seen, ordered=True)
    out = out.sort_values(list(order)).reset_index(drop=True)
    for key in order:
        out[key] = out[key].astype(str)
    return out[columns]


def reconstruction_table(metrics: pd.DataFrame) -> pd.DataFrame:
    """``phase, method, surface`` (lv_endo, lv_epi, rv, mean) + metric means + ``_sd`` columns.

    Args:
        metrics: per-subject table ``method, subject, phase, split, surface`` + ``METRICS``.
    """
    methods = list(pd.unique(metrics["method"])) if not metrics.empty else []
    return _aggregate(metrics, ["method", "subject", "phase"], ["phase", "method", "surface"], list(METRICS),
                      {"phase": list(PHASES), "method": methods, "surface": list(SURFACE_ROWS)})


def registration_table(registration: pd.DataFrame) -> pd.DataFrame:
    """``method, surface`` (lv_endo, lv_epi, rv, mean) + CD/EMD/P2F means + ``_sd`` columns."""
    methods = list(pd.unique(registration["method"])) if not registration.empty else []
    return _aggregate(registration, ["method", "subject"], ["method", "surface"], list(REGISTRATION_METRICS),
                      {"method": methods, "surface": list(SURFACE_ROWS)})


def ablation_table(rows: pd.DataFrame, variants: list[str] | None = None) -> pd.DataFrame:
    """Ablation table: one row per variant (model) and phase, the surface-mean metrics with ``_sd``.

    Args:
        rows: per-subject metrics of the variants (the layout of ``metrics.csv``: ``method, subject,
            phase, split, surface`` + ``METRICS``).
        variants: the variants to keep, in this order (default: every method in ``rows``, in order).

    Returns:
        ``method, phase, n_subjects`` + ``METRICS`` + ``_sd`` columns.
    """
    if variants is not None and not rows.empty:
        rows = rows[rows["method"].isin(variants)]
    table = _aggregate(rows, ["method", "subject", "phase"], ["method", "phase", "surface"], list(METRICS),
                       {"method": list(variants or (pd.unique(rows["method"]) if not rows.empty else [])),
                        "phase": list(PHASES), "surface": list(SURFACE_ROWS)})
    table = table[table["surface"] == "mean"].drop(columns="surface").reset_index(drop=True)
    counts = rows.groupby(["method", "phase"])["subject"].nunique() if not rows.empty else {}
    table.insert(2, "n_subjects", [int(counts.get((m, p), 0)) for m, p in zip(table["method"], table["phase"])])
    return table


# ----------------------------------------------------------------------------------------------------
# Markdown
# ----------------------------------------------------------------------------------------------------
def _fmt(value, digits: int = 3) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    value = float(value)
    return f"{value:.{digits}g}" if abs(value) < 1e-2 and value != 0 else f"{value:.{digits}f}"


def _pm(mean, sd, digits: int = 2) -> str:
    text = _fmt(mean, digits)
    if text == "-":
        return text
    sd_text = _fmt(sd, digits)
    return text if sd_text == "-" else f"{text} ± {sd_text}"


def _markdown(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join(["---"] * len(header)) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def _value(table: pd.DataFrame, metric: str, **where) -> tuple[float, float]:
    sel = table
    for key, val in where.items():
        sel = sel[sel[key] == val]
    if sel.empty:
        return float("nan"), float("nan")
    return float(sel[metric].iloc[0]), float(sel[f"{metric}_sd"].iloc[0])


def reconstruction_markdown(table: pd.DataFrame, title: str = "", n_subjects: int | None = None) -> str:
    """Paper Table 1 layout: rows method, columns ED/ES x CD/EMD/P2F (surface mean, ± SD), a paper row,
    then every metric per surface."""
    main = ["cd_mm", "emd_mm", "p2f_mm"]
    methods = list(pd.unique(table["method"]))
    header = ["Method"] + [f"{p} {HEADERS[m]}" for p in PHASES for m in main]
    rows = [[m] + [_pm(*_value(table, k, phase=p, method=m, surface="mean")) for p in PHASES for k in main]
            for m in methods]
    rows.append([f"*{PAPER_LABEL}*"] + [f"{PAPER_RECONSTRUCTION[p][k]:g}" for p in PHASES for k in main])
    text = f"# {title or 'Reconstruction accuracy'}\n\n"
    if n_subjects is not None:
        text += f"{n_subjects} evaluation subject(s). "
    text += ("Mean ± SD over subjects of the per-subject mean over LV endocardium, LV epicardium and RV "
             "(distances in mm).\n\n")
    text += _markdown(header, rows)
    text += _floor_markdown(table, methods)
    header = ["Phase", "Method", "Surface"] + [HEADERS[m] for m in METRICS]
    rows = [[r["phase"], r["method"], r["surface"]] + [_pm(r[m], r[f"{m}_sd"], 3) for m in METRICS]
            for r in table.to_dict("records")]
    text += "\n## Per surface\n\n" + _markdown(header, rows)
    return text


def _floor_markdown(table: pd.DataFrame, methods: list[str]) -> str:
    """The CD beside its sampling floor, the dense two-sided surface distance and the paper's convention."""
    keys = ["cd_mm", "cd_floor_mm", "s2s_mean_mm", "s2s_p95_mm", "cd_paper_mm2"]
    header = ["Method"] + [f"{p} {HEADERS[k]}" for p in PHASES for k in keys]
    rows = [[m] + [_pm(*_value(table, k, phase=p, method=m, surface="mean")) for p in PHASES for k in keys]
            for m in methods]
    return ("\n## Against the sampling floor\n\nA perfect reconstruction scores the CD floor (the ground truth "
            "against an independent resampling of itself at the same point count), not 0: read CD - floor. The "
            "surface distance (exact point-to-triangle distances of 10,000 samples of each surface to the other, "
            "pooled) has no floor. `CD paper conv.` is the released NDM code's convention (pytorch3d: squared "
            "distances, both directions summed; mm²); see docs/metrics.md.\n\n" + _markdown(header, rows))


def registration_markdown(table: pd.DataFrame, title: str = "", n_subjects: int | None = None) -> str:
    """Paper Table 2 layout: rows method, columns CD/EMD/P2F of the warped ED vs the ES truth (surface mean),
    a paper row, then the values per surface."""
    methods = list(pd.unique(table["method"]))
    metrics = list(REGISTRATION_METRICS)
    header = ["Method"] + [HEADERS[m] for m in metrics]
    rows = [[m] + [_pm(*_value(table, k, method=m, surface="mean")) for k in metrics] for m in methods]
    rows.append([f"*{PAPER_LABEL}*"] + [f"{PAPER_REGISTRATION[k]:g}" if k in PAPER_REGISTRATION else "-"
                                         for k in metrics])
    text = f"# {title or 'ED -> ES registration'}\n\n"
    if n_subjects is not None:
        text += f"{n_subjects} evaluation subject(s). "
    text += ("ED ground-truth samples moved by the displacement of their nearest ED vertex to the same vertex "
             "at ES, compared with the ES ground truth; mean ± SD over subjects of the mean over the three "
             "surfaces (mm). The EMD is exact but of 1,000 of the points (the first of the samples), so it reads "
             "higher than a 3,000-point EMD and is not compared with the reconstruction table's.\n\n")
    text += _markdown(header, rows)
    header = ["Method", "Surface"] + [HEADERS[m] for m in metrics]
    rows = [[r["method"], r["surface"]] + [_pm(r[m], r[f"{m}_sd"], 3) for m in metrics]
            for r in table.to_dict("records")]
    text += "\n## Per surface\n\n" + _markdown(header, rows)
    return text


def clinical_markdown(table: pd.DataFrame, summary: pd.DataFrame, title: str = "") -> str:
    """Mean ± SD of each index per method and for the voxel truth, then the mean absolute errors and biases."""
    header = ["Method", "n"] + [INDEX_HEADERS[k] for k in INDICES]
    rows = []
    for method, group in table.groupby("method", sort=False):
        rows.append([method, str(group["subject"].nunique())]
                    + [_pm(group[k].mean(), group[k].std(ddof=1), INDEX_DIGITS.get(k, 1)) for k in INDICES])
    if not table.empty:
        truth = table.drop_duplicates("subject")
        rows.append(["truth (voxel counts)", str(len(truth))]
                    + [_pm(truth[f"truth_{k}"].mean(), truth[f"truth_{k}"].std(ddof=1), INDEX_DIGITS.get(k, 1))
                       for k in INDICES])
    text = f"# {title or 'Clinical indices'}\n\nMean ± SD over subjects. Meshes: open boundaries fan-capped, " \
           "volume by the divergence theorem; mass = 1.05 g/mL x (epicardial - endocardial volume) at ED; " \
           "SV = EDV - ESV; sphericity = cavity volume / (pi L^3 / 6), L the LV long-axis length " \
           "(basal plane to apex; docs/metrics.md). " \
           "`gt_mesh` is the capped ground-truth mesh (capping error alone).\n\n"
    text += _markdown(header, rows)
    header = ["Method"] + [INDEX_HEADERS[k] for k in INDICES]
    rows = [[r["method"]] + [f"{_fmt(r[f'mae_{k}'], 3)} ({_fmt(r[f'bias_{k}'], 3)})" for k in INDICES]
            for r in summary.to_dict("records")]
    text += "\n## Mean absolute error (mean signed error), method minus voxel truth\n\n" + _markdown(header, rows)
    return text


def ablation_markdown(table: pd.DataFrame, title: str = "") -> str:
    """Rows variant, columns ED/ES x CD/EMD/P2F (surface mean, ± SD), plus NC/ENF/SI per phase."""
    main = ["cd_mm", "emd_mm", "p2f_mm", "nc", "enf", "si"]
    header = ["Variant", "n"] + [f"{p} {HEADERS[m]}" for p in PHASES for m in main]
    rows = []
    for method in pd.unique(table["method"]):
        sub = table[table["method"] == method]
        n = sub["n_subjects"].max() if len(sub) else 0
        cells = []
        for p in PHASES:
            row = sub[sub["phase"] == p]
            cells += [_pm(row[m].iloc[0], row[f"{m}_sd"].iloc[0], 3) if len(row) else "-" for m in main]
        rows.append([str(method), str(n)] + cells)
    return f"# {title or 'Ablation'}\n\nSurface-mean metrics, mean ± SD over evaluation subjects.\n\n" + \
        _markdown(header, rows)


# ----------------------------------------------------------------------------------------------------
# the cohort's tables on disk
# ----------------------------------------------------------------------------------------------------
def _write_csv(frame: pd.DataFrame, path) -> None:
    with atomic_path(path) as tmp:
        frame.to_csv(tmp, index=False, float_format="%.6g")


def write_evaluation_tables(cohort: str, split: str, metrics_csvs: list, registration_csvs: list,
                            volumes_csvs: list, truth_cases: list[dict], labels, out: dict) -> None:
    """Every table of one cohort from the per-method tables and the label maps.

    Args:
        cohort: cohort name (titles); split: the evaluation split (titles).
        metrics_csvs, registration_csvs, volumes_csvs: per-method tables of ``evaluate_method``.
        truth_cases: ``subject, phase, split, mask, gt_dir`` of every evaluated subject and phase.
        labels: the cohort's ``LabelMap``.
        out: paths keyed ``metrics, reconstruction, reconstruction_md, registration, registration_md,
            clinical, clinical_summary, clinical_md``.
    """
    metrics = read_tables(metrics_csvs)
    if metrics.empty:
        metrics = pd.DataFrame(columns=[*METRIC_KEYS, *METRICS])
    registration = read_tables(registration_csvs)
    if registration.empty:
        registration = pd.DataFrame(columns=[*REGISTRATION_KEYS, *REGISTRATION_METRICS])
    volumes = read_tables(volumes_csvs)
    voxels, gt_mesh = truth_volumes(truth_cases, labels)
    frames = [v for v in (volumes, gt_mesh) if not v.empty]
    volumes = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(columns=[*VOLUME_KEYS, *VOLUMES])
    n_subjects = int(metrics["subject"].nunique()) if not metrics.empty else 0
    suffix = f"({cohort}, {split} split)"
    _write_csv(metrics, out["metrics"])
    recon = reconstruction_table(metrics)
    _write_csv(recon, out["reconstruction"])
    write_text(out["reconstruction_md"],
               reconstruction_markdown(recon, f"Reconstruction accuracy {suffix}", n_subjects))
    reg = registration_table(registration)
    _write_csv(reg, out["registration"])
    n_reg = int(registration["subject"].nunique()) if not registration.empty else 0
    write_text(out["registration_md"], registration_markdown(reg, f"ED -> ES registration {suffix}", n_reg))
    clinical = clinical_table(volumes, voxels)
    summary = clinical_summary(clinical)
    _write_csv(clinical, out["clinical"])
    _write_csv(summary, out["clinical_summary"])
    write_text(out["clinical_md"], clinical_markdown(clinical, summary, f"Clinical indices {suffix}"))


def write_ablation_table(metrics_csvs: list, variants: list[str], out_csv, out_md, title: str = "") -> None:
    """``ablation.csv`` and ``ablation.md`` from the variants' per-subject metrics tables."""
    metrics = read_tables(metrics_csvs)
    if metrics.empty:
        metrics = pd.DataFrame(columns=["method", "subject", "phase", "split", "surface", *METRICS])
    table = ablation_table(metrics, variants)
    _write_csv(table, out_csv)
    write_text(out_md, ablation_markdown(table, title))
