"""Planning of synthesis, input QC and preparation (rules/synthetic.smk, rules/prepare.smk)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ndm.anatomy import SURFACES, LabelMap
from ndm.workflow.cohort_set import CohortSet
from ndm.workflow.config import WorkflowConfig
from ndm.workflow.layout import Layout


class PreparationPlan:
    """Which files synthesis, input QC and preparation read and write, per cohort."""

    def __init__(self, config: WorkflowConfig, cohorts: CohortSet, layout: Layout):
        self.config, self.cohorts, self.layout = config, cohorts, layout

    def synthetic_settings(self, cohort: str) -> dict[str, Any]:
        """The generator settings of a synthetic cohort (``cohorts.NAME.synthetic``)."""
        settings = self.cohorts.configured[cohort].synthetic
        if settings is None:
            raise ValueError(f"cohort {cohort} is not synthetic")
        return settings

    def qc_inputs(self, cohort: str) -> list[str]:
        """The files input QC checks: every generated mask of a synthetic cohort; the listed files of a sheet
        that exist (a missing one is reported by QC as rejected, not a missing input of the job)."""
        c = self.cohorts.configured[cohort]
        files = [f for s, p in c.subject_phases for f in c.inputs(s, p)]
        return files if c.kind == "synthetic" else [f for f in files if Path(f).exists()]

    def qc_runtime(self, cohort: str) -> int:
        """Minutes for the QC of a cohort: 5 + 1 per 20 subject-phases."""
        return 5 + len(self.cohorts.configured[cohort].subject_phases) // 20

    def mask(self, cohort: str, subject: str, phase: str) -> str:
        """The label map of one subject-phase."""
        return self.cohorts.configured[cohort].mask(subject, phase)

    def contour_files(self, cohort: str, subject: str, phase: str) -> dict[str, str]:
        """The guide-point file (``gp``) and slice-info file (``slices``) of one subject-phase."""
        row = self.cohorts.configured[cohort].row(subject, phase)
        return {"gp": str(row["gp"]), "slices": str(row["slices"])}

    def stack_files(self, cohort: str, subject: str, phase: str) -> dict[str, str]:
        """The SAX stack (``sax``) and the LAX files the sheet lists (``lax_2ch``, ...) of one subject-phase."""
        return self.cohorts.configured[cohort].stack_files(subject, phase)

    def label_map(self, cohort: str) -> LabelMap | None:
        """The cohort's label map with its preset name (the planes JSON's provenance names it); None for contours."""
        return self.cohorts.configured[cohort].labels

    def per_case(self, name: str, cohort: str, **fields: str) -> list[str]:
        """Layout path ``name`` for every subject-phase of ``cohort`` after QC, in sheet order."""
        return [self.layout.path(name, cohort=cohort, subject=s, phase=p, **fields)
                for s, p in self.cohorts[cohort].subject_phases]

    def qc_render_inputs(self, cohort: str) -> dict[str, list[str]]:
        """Ground truth, clouds and planes of every subject-phase, for the QC pictures."""
        return {"gt": self.per_case("gt_surface", cohort, surface=SURFACES[0]),
                "points": self.per_case("points", cohort), "planes": self.per_case("planes", cohort)}

    def qc_titles(self, cohort: str) -> list[str]:
        """One title per QC picture: ``"{subject} {phase}"``."""
        return [f"{s} {p}" for s, p in self.cohorts[cohort].subject_phases]

    def table_inputs(self, cohort: str) -> dict[str, list[str]]:
        """Clouds (and masks, where there are masks) of every subject-phase, for the preparation table."""
        c = self.cohorts[cohort]
        masks = [c.mask(s, p) for s, p in c.subject_phases] if c.has_masks else []
        return {"points": self.per_case("points", cohort), "masks": masks}

    def outputs(self, cohort: str) -> list[str]:
        """Every per-subject preparation file of one cohort, its QC table, summary table and QC montage."""
        c = self.cohorts.configured[cohort]
        names = (("gt_surface", "points", "model_input") if c.has_masks else ("points",))
        files = [f for name in names for f in self.per_case(name, cohort, surface=SURFACES[0])]
        files += [self.layout.path("qc_table", cohort=cohort),
                  self.layout.path("table", cohort=cohort, name="preparation.csv")]
        if self.config.qc_render and c.has_masks:
            files.append(self.layout.path("qc_montage", cohort=cohort))
        return files
