"""The configured cohorts and, once input QC has run, the subjects each stage uses.

Synthetic cohorts are known from ``n`` (a generated mask that fails QC stops the run: a generator bug).
Sheet cohorts (label maps, contours or segmentation stacks) leave out every subject whose inputs QC rejected;
their verdicts are read from the cohort's QC table, whose path ``qc_table(cohort)`` answers. In the workflow
that callable is the input-QC checkpoint (``checkpoints.input_qc.get(cohort=...)``), so a stage that needs a
sheet cohort's subjects waits for that cohort's QC job; nothing is read or written while Snakemake parses the
workflow.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping

from ndm.cohorts import Cohort
from ndm.validation import read_verdicts, rejected_subjects

NO_MATCH = "(?!x)x"
"""A regular expression that matches nothing (a wildcard constraint for an empty set of names)."""


def name_pattern(names: list[str]) -> str:
    """A wildcard constraint matching exactly ``names`` (one that matches nothing when empty)."""
    return "|".join(map(re.escape, names)) if names else NO_MATCH


def _in_split(cohort: Cohort, split: str) -> list[str]:
    """Subjects of ``cohort`` in ``split`` (``all``: every subject), sorted."""
    return cohort.subjects if split == "all" else cohort.subjects_in(split)


class CohortSet:
    """Every configured cohort (``configured``), the target cohorts, and each cohort after input QC."""

    def __init__(self, configured: Mapping[str, Cohort], targets: list[str], qc_table: Callable[[str], str]):
        """
        Args:
            configured: every cohort of the config, as its sheet or ``n`` lists it.
            targets: the cohorts the per-cohort targets build (``cohorts_only``, else all).
            qc_table: cohort name -> path of its QC table (``qc.csv``), once that table exists.
        """
        self.configured = dict(configured)
        self.targets = list(targets)
        self._qc_table = qc_table

    @property
    def names(self) -> list[str]:
        """Every configured cohort, in config order."""
        return list(self.configured)

    def __getitem__(self, name: str) -> Cohort:
        """Cohort ``name`` as the stages after input QC see it (rejected subjects of a sheet left out)."""
        cohort = self.configured[name]
        if cohort.kind == "synthetic":
            return cohort
        return cohort.without(rejected_subjects(read_verdicts(self._qc_table(name))))

    def require(self, names: tuple[str, ...] | list[str], key: str) -> list[str]:
        """``names`` when each is a configured cohort; else a one-line ``ValueError`` naming config ``key``."""
        unknown = [n for n in names if n not in self.configured]
        if unknown:
            raise ValueError(f"{key} names unknown cohort(s) {', '.join(unknown)}; configured: {', '.join(self.names)}")
        return list(names)

    def of_kind(self, *kinds: str) -> list[str]:
        """Names of the cohorts whose inputs are of one of ``kinds`` (synthetic, masks, contours, stacks)."""
        return [name for name, c in self.configured.items() if c.kind in kinds]

    def pattern(self, *kinds: str) -> str:
        """A wildcard constraint matching the cohorts of ``kinds``."""
        return name_pattern(self.of_kind(*kinds))

    def targets_with_masks(self) -> list[str]:
        """Target cohorts with label maps, i.e. with ground truth (synthetic or mask sheets)."""
        return [c for c in self.targets if self.configured[c].has_masks]

    def labels(self, name: str) -> dict[str, int] | None:
        """The label numbers of cohort ``name`` (None for contours)."""
        labels = self.configured[name].labels
        return labels.as_dict() if labels is not None else None

    def subjects(self, name: str, split: str) -> list[str]:
        """Subjects of cohort ``name`` after QC in ``split`` (``all``: every subject), sorted."""
        return _in_split(self[name], split)

    def planned_count(self, name: str, split: str) -> int:
        """Subject-phases of cohort ``name`` in ``split`` as configured, before QC (an upper bound).

        Job resources (``runtime``) use it: a resource that waited for the input-QC checkpoint cannot be planned
        (Snakemake >= 9.17 stops the dry run with ``'int' object has no attribute 'constrain'``).
        """
        cohort = self.configured[name]
        return sum(len(cohort.phases(s)) for s in _in_split(cohort, split))

    def cases(self, name: str, subjects: list[str]) -> list[tuple[str, str]]:
        """(subject, phase) of every phase of ``subjects`` in cohort ``name``, subjects in the given order."""
        cohort = self[name]
        return [(s, p) for s in subjects for p in cohort.phases(s)]
