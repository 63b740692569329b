"""The synthetic cohort on disk: subject ids, seeded splits, masks + truth files and the sample sheet."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable, Mapping

from ndm.anatomy import PHASES, LabelMap
from ndm.cohorts import assign_splits, subject_ids
from ndm.io.atomic import write_json, write_text
from ndm.io.nifti import save_label_map

from .subject import DEFAULT_LABELS, SyntheticSubject, generate_subject


def write_subject(subject: SyntheticSubject, out_dir: Path) -> dict[str, Path]:
    """Write ``out_dir/masks/{subject}_{phase}.nii.gz`` and ``out_dir/truth/{subject}.json`` atomically.

    Returns:
        phase -> mask path.
    """
    out_dir = Path(out_dir)
    paths: dict[str, Path] = {}
    for phase in PHASES:
        path = out_dir / "masks" / f"{subject.subject}_{phase}.nii.gz"
        save_label_map(path, subject.labels[phase], subject.affines[phase])
        paths[phase] = path
    write_json(out_dir / "truth" / f"{subject.subject}.json", subject.truth)
    return paths


def generate_planned_subject(subject_id: str, seed: int, settings: Mapping[str, Any],
                             labels: LabelMap = DEFAULT_LABELS) -> SyntheticSubject:
    """Subject ``subject_id`` (``sub-{index}``) of a configured synthetic cohort (``cohorts.NAME.synthetic``:
    ``population``, default normal, and ``overrides``), as the workflow's ``synthesise_subject`` makes it."""
    return generate_subject(int(subject_id.split("-")[-1]), seed, settings.get("population", "normal"), labels,
                            settings.get("overrides"), subject_id=subject_id)


def sheet_rows(n: int, seed: int, split: Mapping[str, float]) -> list[dict[str, str]]:
    """Cohort sheet rows ``{subject, phase, mask, split}``, mask paths relative to the cohort folder."""
    splits = assign_splits(n, split, seed)
    return [{"subject": sid, "phase": phase, "mask": f"masks/{sid}_{phase}.nii.gz", "split": splits[sid]}
            for sid in subject_ids(n) for phase in PHASES]


def write_sheet(out_dir: Path, rows: list[dict[str, str]]) -> Path:
    """Write ``out_dir/sheet.tsv`` (columns subject, phase, mask, split) atomically; returns its path."""
    columns = ("subject", "phase", "mask", "split")
    lines = ["\t".join(columns)] + ["\t".join(str(row[c]) for c in columns) for row in rows]
    path = Path(out_dir) / "sheet.tsv"
    write_text(path, "\n".join(lines) + "\n")
    return path


def generate_cohort(out_dir: Path, n: int, seed: int, population: str | Mapping[str, Any] = "normal",
                    labels: LabelMap = DEFAULT_LABELS, split: Mapping[str, float] | None = None,
                    overrides: Mapping[str, Any] | None = None,
                    progress: Callable[[str], None] | None = None) -> Path:
    """Generate and write ``n`` subjects (masks, truth) and ``out_dir/sheet.tsv``; returns the sheet path.

    ``split`` defaults to ``{"train": 0.6, "val": 0.2, "test": 0.2}``; ``progress`` is called with each
    subject id once it is written.
    """
    split = {"train": 0.6, "val": 0.2, "test": 0.2} if split is None else split
    rows = sheet_rows(n, seed, split)
    for i, sid in enumerate(subject_ids(n)):
        subject = generate_subject(i, seed, population, labels, overrides, subject_id=sid)
        write_subject(subject, Path(out_dir))
        if progress is not None:
            progress(subject.subject)
    return write_sheet(Path(out_dir), rows)
