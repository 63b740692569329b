"""Planning of the evaluation against ground truth (rules/evaluate.smk): cases, tables, Figs. 6-7, ablation.

Each cohort's evaluation split (``evaluate.split``) is evaluated per method (metrics, ED->ES registration,
capped-mesh volumes), then tabulated and drawn. Only cohorts with label maps have ground truth.
"""

from __future__ import annotations

from typing import Any

from ndm.anatomy import SURFACES
from ndm.workflow.cohort_set import CohortSet
from ndm.workflow.config import WorkflowConfig
from ndm.workflow.layout import Layout
from ndm.workflow.reconstruction import ReconstructionPlan

SURFACE_FILES = [f"{s}.vtp" for s in SURFACES]
EVALUATION_TABLES = ("metrics.csv", "reconstruction.csv", "reconstruction.md", "registration.csv", "registration.md",
                     "clinical.csv", "clinical_summary.csv", "clinical.md")
EVALUATION_FIGURES = ("fig6.png", "fig7.png")
ABLATION_TABLES = ("ablation.csv", "ablation.md")


def surfaces_of(folders: list[str]) -> list[str]:
    """The three surface meshes in each of ``folders``."""
    return [f"{d}/{name}" for d in folders for name in SURFACE_FILES]


class EvaluationPlan:
    """Evaluated cohorts, their cases, and the inputs and outputs of every evaluation rule."""

    def __init__(self, config: WorkflowConfig, cohorts: CohortSet, layout: Layout, recon: ReconstructionPlan):
        self.config, self.cohorts, self.layout, self.recon = config, cohorts, layout, recon
        self.settings = config.evaluate

    def subjects(self, cohort: str) -> list[str]:
        """Subjects of the evaluation split (``all``: every subject), sorted."""
        return self.cohorts.subjects(cohort, self.settings.split)

    def planned_case_count(self, cohort: str) -> int:
        """Evaluated subject-phases as configured, before input QC: what job runtimes are sized by."""
        return self.cohorts.planned_count(cohort, self.settings.split)

    def cases(self, cohort: str, method: str | None = None) -> list[dict[str, Any]]:
        """One dict per evaluated (subject, phase): subject, phase, split, gt_dir, mask (+ recon_dir of ``method``)."""
        c = self.cohorts[cohort]
        split = dict(zip(c.table["subject"], c.table["split"]))
        cases = []
        for subject, phase in self.cohorts.cases(cohort, self.subjects(cohort)):
            case = {"subject": subject, "phase": phase, "split": split[subject], "mask": c.mask(subject, phase),
                    "gt_dir": self.layout.path("gt_dir", cohort=cohort, subject=subject, phase=phase)}
            if method is not None:
                case["recon_dir"] = self.recon_dir(cohort, method, subject, phase)
            cases.append(case)
        return cases

    def recon_dir(self, cohort: str, method: str, subject: str, phase: str) -> str:
        """The reconstruction folder of one subject-phase by ``method``."""
        return self.layout.path("recon_dir", cohort=cohort, method=method, subject=subject, phase=phase)

    def method_inputs(self, cohort: str, method: str) -> dict[str, list[str]]:
        """Ground-truth and reconstructed surfaces of every case of one method."""
        cases = self.cases(cohort, method)
        return {"gt": surfaces_of([c["gt_dir"] for c in cases]),
                "recon": self.recon.consumed(cohort, method, [c["recon_dir"] for c in cases], SURFACE_FILES)}

    def per_method(self, cohort: str, name: str, methods: tuple[str, ...] | None = None) -> list[str]:
        """The per-method table ``name`` (metrics, registration, volumes) of every evaluated method."""
        return [self.layout.path("eval_table", cohort=cohort, method=m, name=name)
                for m in (self.settings.methods if methods is None else methods)]

    def table_inputs(self, cohort: str) -> dict[str, list[str]]:
        """Per-method tables, masks and ground truth of the cohort's evaluation tables."""
        cases = self.cases(cohort)
        inputs = {name: self.per_method(cohort, name) for name in ("metrics", "registration", "volumes")}
        return {**inputs, "masks": sorted({c["mask"] for c in cases}), "gt": surfaces_of([c["gt_dir"] for c in cases])}

    def figure_subjects(self, cohort: str) -> list[str]:
        """Subjects drawn in Figs. 6-7: the first ``evaluate.figure_subjects`` (a count), or those named."""
        chosen, subjects = self.settings.figure_subjects, self.subjects(cohort)
        if isinstance(chosen, int):
            return subjects[:chosen]
        return [s for s in chosen if s in subjects]

    def fig6_cases(self, cohort: str) -> list[dict[str, Any]]:
        """Evaluation cases of the figure subjects, each with the recon folder of every method."""
        chosen = self.figure_subjects(cohort)
        cases = [c for c in self.cases(cohort) if c["subject"] in chosen]
        for c in cases:
            c["recon_dirs"] = {m: self.recon_dir(cohort, m, c["subject"], c["phase"]) for m in self.settings.methods}
        return cases

    def fig7_case(self, cohort: str) -> dict[str, Any] | None:
        """The first figure subject (else the first evaluation subject) with both phases, or None."""
        c = self.cohorts[cohort]
        for subject in self.figure_subjects(cohort) + self.subjects(cohort):
            if {"ED", "ES"} <= set(c.phases(subject)):
                gt = {p: self.layout.path("gt_dir", cohort=cohort, subject=subject, phase=p) for p in ("ED", "ES")}
                return {"subject": subject, "gt_ed": gt["ED"], "gt_es": gt["ES"],
                        "recon_dirs": {m: (self.recon_dir(cohort, m, subject, "ED"),
                                           self.recon_dir(cohort, m, subject, "ES")) for m in self.settings.methods}}
        return None

    def figure_inputs(self, cohort: str) -> list[str]:
        """Every ground-truth and reconstruction input of Figs. 6 and 7, sorted."""
        gt, recon = [], {m: [] for m in self.settings.methods}
        for case in self.fig6_cases(cohort):
            gt.append(case["gt_dir"])
            for m, folder in case["recon_dirs"].items():
                recon[m].append(folder)
        case = self.fig7_case(cohort)
        if case is not None:
            gt += [case["gt_ed"], case["gt_es"]]
            for m, folders in case["recon_dirs"].items():
                recon[m] += list(folders)
        files = surfaces_of(gt)
        for m, folders in recon.items():
            files += self.recon.consumed(cohort, m, folders, SURFACE_FILES)
        return sorted(set(files))

    def method_runtime(self, cohort: str) -> int:
        """Minutes for one method's evaluation: 10 + 1 per planned case (exact EMD at 3,000 points)."""
        return 10 + self.planned_case_count(cohort)

    def table_runtime(self, cohort: str) -> int:
        """Minutes for the evaluation tables: 5 + 1 per 10 planned cases."""
        return 5 + self.planned_case_count(cohort) // 10

    def cohort_names(self) -> list[str]:
        """Target cohorts with ground truth that ``evaluate.cohorts`` lists (default: all of them)."""
        listed = self.settings.cohorts
        return [c for c in self.cohorts.targets_with_masks() if listed is None or c in listed]

    def outputs(self, cohort: str) -> list[str]:
        """Every table and figure of one cohort's evaluation."""
        return ([self.layout.path("table", cohort=cohort, name=t) for t in EVALUATION_TABLES]
                + [self.layout.path("figure", cohort=cohort, name=f) for f in EVALUATION_FIGURES])

    def ablation_outputs(self, cohort: str) -> list[str]:
        """The ablation table of one cohort (``.csv`` and ``.md``)."""
        return [self.layout.path("table", cohort=cohort, name=t) for t in ABLATION_TABLES]
