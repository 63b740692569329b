"""Input QC: one verdict (ok / warning / rejected, with a one-line reason) per subject-phase input.

Label maps are checked for: a readable NIfTI file, 3-D data, sane voxel spacing and geometry (a
degenerate affine repaired from the pixel spacing is a warning), a non-empty mask, every configured label
present and no unexpected one (wrong label numbers), one connected component per structure, and volumes
in a physiological range. Guide-point files are checked for: the required columns, finite coordinates, a
readable slice-info file, and enough points on every model surface. Segmentation stacks (``type: stacks``)
are imported as ``ndm import-stack`` imports them (:func:`ndm.io.stack.read_scan`: slice geometry, the
preset's numbers, the LAX files' frame of reference, a contour of every surface), their Simpson's volumes
checked against the same physiological ranges; LV and RV numbers that look swapped are a warning.

Verdicts of files that have not changed (same path, size, modification time and checks) are kept in a
JSON cache, so the workflow's ``input_qc`` job rechecks a large cohort after one file changed without
rereading the others. :func:`read_verdicts` reads the QC table that job writes.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import ndimage

from ndm.anatomy import SURFACES, LabelMap
from ndm.errors import InputError
from ndm.io.atomic import write_json
from ndm.io.gp import read_guide_points, read_slice_info, split_guide_points
from ndm.io.nifti import load_label_map

STATUSES = ("ok", "warning", "rejected")
SPACING_RANGE_MM = (0.1, 10.0)
VOLUME_RANGE_ML = {"lv_blood_pool": (10.0, 600.0), "lv_myocardium": (20.0, 500.0), "rv_blood_pool": (10.0, 700.0)}
SECOND_PIECE_FRACTION = 0.05
MIN_POINTS_PER_SURFACE = 20
QC_COLUMNS = ("subject", "phase", "status", "reason", "file")
#: How a stack cohort's wrong label numbers are fixed.
STACK_LABELS_FIX = "set the cohort's labels: in the config to the right preset or the three numbers"


@dataclass(frozen=True)
class Verdict:
    """The QC result of one input: ``status`` in STATUSES and the reasons joined into one line."""

    status: str
    reason: str = ""

    @classmethod
    def of(cls, problems: list[str], warnings: list[str]) -> "Verdict":
        if problems:
            return cls("rejected", "; ".join(problems))
        return cls("warning", "; ".join(warnings)) if warnings else cls("ok")


def _components(mask: np.ndarray) -> list[int]:
    """Voxel counts of the 26-connected pieces of a boolean mask, largest first."""
    pieces, n = ndimage.label(mask, structure=np.ones((3, 3, 3), bool))
    return sorted(np.bincount(pieces.ravel())[1:].tolist(), reverse=True) if n else []


def check_label_map(path: str | Path, labels: LabelMap) -> Verdict:
    """QC of one HR label map against the cohort's label numbers."""
    try:
        volume = load_label_map(path)
    except InputError as err:
        return Verdict("rejected", err.problem)
    warnings = list(volume.warnings)
    spacing = volume.spacing
    low, high = SPACING_RANGE_MM
    if np.any(spacing < low) or np.any(spacing > high):
        return Verdict("rejected", f"voxel spacing {np.round(spacing, 4).tolist()} mm outside {low}-{high} mm "
                                   "(wrong pixdim or affine units?)")
    present = sorted(int(v) for v in np.unique(volume.data) if v != 0)
    if not present:
        return Verdict("rejected", "mask is empty (no labelled voxel)")
    expected = labels.as_dict()
    missing = [f"{name} = {value}" for name, value in expected.items() if value not in present]
    extra = sorted(set(present) - set(expected.values()))
    if missing and extra:
        return Verdict("rejected", f"wrong label numbers: found {present}, expected {sorted(expected.values())} "
                                   f"({', '.join(f'{n} = {v}' for n, v in expected.items())}); "
                                   "set the cohort's labels: in the config")
    if missing:
        return Verdict("rejected", f"label(s) absent: {', '.join(missing)}")
    if extra:
        warnings.append(f"unexpected label(s) {extra} ignored")
    problems = []
    for name, value in expected.items():
        pieces = _components(volume.data == value)
        ml = [n * volume.voxel_volume_ml for n in pieces]
        if len(pieces) > 1 and pieces[1] >= SECOND_PIECE_FRACTION * pieces[0]:
            problems.append(f"{name} in {len(pieces)} disconnected pieces ({ml[0]:.1f} and {ml[1]:.1f} mL)")
        elif len(pieces) > 1:
            warnings.append(f"{name}: {len(pieces) - 1} small island(s) ({sum(ml[1:]):.2f} mL)")
        lo, hi = VOLUME_RANGE_ML[name]
        if not lo <= sum(ml) <= hi:
            problems.append(f"{name} volume {sum(ml):.1f} mL outside the plausible {lo:.0f}-{hi:.0f} mL")
    return Verdict.of(problems, warnings)


def check_contours(gp_file: str | Path, slice_info: str | Path,
                   min_points: int = MIN_POINTS_PER_SURFACE) -> Verdict:
    """QC of one biv-me guide-point file and its slice-info file."""
    try:
        slices = read_slice_info(slice_info)
        points, _ = split_guide_points(read_guide_points(gp_file), slices)
    except InputError as err:
        return Verdict("rejected", f"{Path(err.path).name if err.path else ''}: {err.problem}".lstrip(": "))
    except (pd.errors.ParserError, UnicodeDecodeError, ValueError) as err:
        return Verdict("rejected", f"not a readable guide-point table ({type(err).__name__})")
    counts = points["surface"].value_counts()
    short = [f"{s} has {int(counts.get(s, 0))} point(s)" for s in SURFACES if counts.get(s, 0) < min_points]
    if short:
        return Verdict("rejected", f"{'; '.join(short)} (need >= {min_points} per surface)")
    unknown = sorted(set(points["plane"]) - {f"slice{i:02d}" for i in slices})
    warnings = [f"points on slice(s) {unknown} missing from the slice-info file"] if unknown else []
    return Verdict.of([], warnings)


def check_stack(sax: str | Path, lax: list[str], labels: LabelMap) -> Verdict:
    """QC of one SAX stack and its LAX files: rejected with ``ndm import-stack``'s one-line problem and fix."""
    from ndm.io.stack import read_scan  # skimage, only where a stack cohort is checked

    absent = [Path(f).name for f in [sax, *lax] if not Path(f).exists()]
    if absent:
        return Verdict("rejected", f"{', '.join(absent)}: file not found (check the sax and lax_* columns of the "
                                   "cohort sheet)")
    try:
        scan = read_scan(sax, lax, labels, labels_fix=STACK_LABELS_FIX)
    except InputError as err:
        where = Path(err.path).name if err.path else ""
        return Verdict("rejected", f"{where}: {err.problem}{f' ({err.fix})' if err.fix else ''}".lstrip(": "))
    simpson = scan.layout["stack"]["simpson"]
    problems = [f"{name} Simpson's volume {simpson[f'{name}_ml']:.1f} mL outside the plausible {lo:.0f}-{hi:.0f} mL"
                for name, (lo, hi) in VOLUME_RANGE_ML.items() if not lo <= simpson[f"{name}_ml"] <= hi]
    return Verdict.of(problems, [scan.warning] if scan.warning else [])


def _fingerprint(files: list[str], checks: str) -> str:
    parts = [checks]
    for f in files:
        path = Path(f)
        stat = path.stat() if path.exists() else None
        parts.append(f"{path.resolve()}:{stat.st_size}:{stat.st_mtime_ns}" if stat else f"{path}:missing")
    return "|".join(parts)


def validate_cohort(cohort, cache: str | Path | None = None) -> pd.DataFrame:
    """Verdicts of every subject-phase of ``cohort`` (an ``ndm.cohorts.Cohort``): columns QC_COLUMNS.

    ``cache`` (a JSON file) keeps verdicts of unchanged files between calls; it is rewritten atomically.
    """
    stored = {}
    if cache is not None and Path(cache).exists():
        try:
            stored = json.loads(Path(cache).read_text())
        except json.JSONDecodeError:
            stored = {}
    labels = cohort.labels.as_dict() if cohort.labels is not None else None
    checks = f"{cohort.kind}:{labels}:{MIN_POINTS_PER_SURFACE}:{SPACING_RANGE_MM}:{VOLUME_RANGE_ML}"
    rows, fresh = [], {}
    for subject, phase in cohort.subject_phases:
        files = cohort.inputs(subject, phase)
        key = _fingerprint(files, checks)
        if key in stored:
            verdict = Verdict(**stored[key])
        elif cohort.has_masks:
            verdict = check_label_map(files[0], cohort.labels)
        elif cohort.kind == "stacks":
            verdict = check_stack(files[0], files[1:], cohort.labels)
        else:
            verdict = check_contours(*files)
        fresh[key] = asdict(verdict)
        rows.append({"subject": subject, "phase": phase, "status": verdict.status, "reason": verdict.reason,
                     "file": files[0]})
    if cache is not None and fresh != stored:
        write_json(cache, fresh)
    return pd.DataFrame(rows, columns=list(QC_COLUMNS))


def read_verdicts(path: str | Path) -> pd.DataFrame:
    """The QC table written from :func:`validate_cohort` (``qc.csv``): every column as text, empty reasons ''."""
    return pd.read_csv(path, dtype=str, keep_default_na=False)


def rejected_subjects(verdicts: pd.DataFrame) -> set[str]:
    """Subjects with at least one rejected phase (both phases are dropped: registration needs the pair)."""
    return set(verdicts.loc[verdicts["status"] == "rejected", "subject"])


def first_rejection(verdicts: pd.DataFrame, cohort: str) -> str | None:
    """One line naming the first rejected input of ``cohort`` and why, or None when none was rejected."""
    bad = verdicts[verdicts["status"] == "rejected"]
    if bad.empty:
        return None
    row = bad.iloc[0]
    return (f"{row['file']} (cohort {cohort}, subject {row['subject']} {row['phase']}): {row['reason']}; "
            "fix or remove the input, or set on_bad_input: skip")


def qc_stop_reason(verdicts: pd.DataFrame, cohort: str, kind: str, on_bad_input: str) -> str | None:
    """Why the run must stop after QC of ``cohort`` (of ``kind``), or None when it goes on.

    A rejected generated mask always stops it (a generator bug); a rejected sheet input stops it only with
    ``on_bad_input: fail`` (with ``skip`` the subject is left out).
    """
    rejection = first_rejection(verdicts, cohort)
    if rejection is None:
        return None
    if kind == "synthetic":
        return f"a generated mask failed input QC (a generator bug): {rejection}"
    return f"input QC rejected {rejection}" if on_bad_input == "fail" else None
