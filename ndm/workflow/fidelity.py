"""Planning of the tables of cohorts without ground truth, contours and segmentation stacks (rules/contours.smk):
each method is measured from the input contour points to its surfaces and, where the sheet lists them, against
the peer tool's meshes (data fidelity); its clinical indices are tabulated, for stacks beside Simpson's from
the SAX segmentation. The evaluated subjects are the evaluation split (``evaluate.split``); the methods are
``fidelity.methods``."""

from __future__ import annotations

from typing import Any

from ndm.anatomy import SURFACES, LabelMap
from ndm.workflow.cohort_set import CohortSet
from ndm.workflow.config import WorkflowConfig
from ndm.workflow.evaluation import SURFACE_FILES
from ndm.workflow.layout import Layout
from ndm.workflow.reconstruction import ReconstructionPlan

FIDELITY_TABLES = ("fidelity.csv", "fidelity_subjects.csv", "peer_agreement.csv", "fidelity.md")
CLINICAL_TABLE = "clinical.csv"


class FidelityPlan:
    """Cases, inputs and outputs of the ``fidelity`` and ``cohort_clinical`` rules."""

    def __init__(self, config: WorkflowConfig, cohorts: CohortSet, layout: Layout, recon: ReconstructionPlan):
        self.config, self.cohorts, self.layout, self.recon = config, cohorts, layout, recon

    @property
    def methods(self) -> list[str]:
        """``fidelity.methods`` (default: ``ndm`` and every refined method)."""
        return list(self.config.fidelity_methods)

    def cases(self, cohort: str) -> list[dict[str, Any]]:
        """One dict per evaluated subject-phase: points, planes, recon_dirs and, if listed, the peer's meshes."""
        c = self.cohorts[cohort]
        cases = []
        for subject, phase in self.cohorts.cases(cohort, self.cohorts.subjects(cohort, self.config.evaluate.split)):
            where = {"cohort": cohort, "subject": subject, "phase": phase}
            case = {"subject": subject, "phase": phase, "points": self.layout.path("points", **where),
                    "planes": self.layout.path("planes", **where),
                    "recon_dirs": {m: self.layout.path("recon_dir", method=m, **where) for m in self.methods}}
            if c.has_peer:
                row = c.row(subject, phase)
                case["peer"] = {s: str(row[f"peer_{s}"]) for s in SURFACES}
            cases.append(case)
        return cases

    def inputs(self, cohort: str) -> list[str]:
        """Clouds, planes, every method's reconstructions and the peer's meshes of every case."""
        cases = self.cases(cohort)
        files = [c["points"] for c in cases] + [c["planes"] for c in cases]
        for m in self.methods:
            files += self.recon.consumed(cohort, m, [c["recon_dirs"][m] for c in cases], SURFACE_FILES)
        return files + [p for c in cases for p in c.get("peer", {}).values()]

    def runtime(self, cohort: str) -> int:
        """Minutes: 5 + 1 per planned case (before input QC)."""
        return 5 + self.cohorts.planned_count(cohort, self.config.evaluate.split)

    def clinical_cases(self, cohort: str) -> list[dict[str, Any]]:
        """The cases of :meth:`cases`, each with its SAX stack (``sax``) in a segmentation-stack cohort."""
        c = self.cohorts[cohort]
        cases = self.cases(cohort)
        if c.kind == "stacks":
            for case in cases:
                case["sax"] = c.stack_files(case["subject"], case["phase"])["sax"]
        return cases

    def simpson_labels(self, cohort: str) -> LabelMap | None:
        """The label map Simpson's volumes are counted with: a stack cohort's; None (no Simpson) otherwise."""
        c = self.cohorts.configured[cohort]
        return c.labels if c.kind == "stacks" else None

    def clinical_inputs(self, cohort: str) -> list[str]:
        """Every method's reconstructions of every case, and the SAX stacks of a stack cohort."""
        cases = self.clinical_cases(cohort)
        files = [c["sax"] for c in cases if "sax" in c]
        for m in self.methods:
            files += self.recon.consumed(cohort, m, [c["recon_dirs"][m] for c in cases], SURFACE_FILES)
        return files

    def outputs(self, cohort: str) -> list[str]:
        """The fidelity tables and the clinical table of one cohort without ground truth."""
        return [self.layout.path("table", cohort=cohort, name=t) for t in (*FIDELITY_TABLES, CLINICAL_TABLE)]
