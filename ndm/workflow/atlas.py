"""Planning of the population atlas of the parameter functions (rules/atlas.smk): per cohort, then all cohorts."""

from __future__ import annotations

from ndm.workflow.cohort_set import CohortSet
from ndm.workflow.config import WorkflowConfig
from ndm.workflow.layout import Layout
from ndm.workflow.reconstruction import ReconstructionPlan

ATLAS_FILES = ("atlas.csv", "parameters.csv", "contraction.csv", "fig8.png", "fig8.pdf", "fig8_rv.png", "fig8_groups.png",
               "mean_ED.vtp", "mean_ES.vtp", "mean_shape.png", "summary.md")
ALL_COHORTS_FILES = ("atlas.csv", "fig8_cohorts.png")


class AtlasPlan:
    """The atlas subjects of each cohort and the files of every atlas rule."""

    def __init__(self, config: WorkflowConfig, cohorts: CohortSet, layout: Layout, recon: ReconstructionPlan):
        self.config, self.cohorts, self.layout, self.recon = config, cohorts, layout, recon
        self.settings = config.atlas

    def subjects(self, cohort: str) -> list[str]:
        """Subjects of ``atlas.split`` in ``cohort``; a one-line error when there is none."""
        subjects = self.cohorts.subjects(cohort, self.settings.split)
        if not subjects:
            raise ValueError(f"atlas: cohort {cohort} has no subject in split '{self.settings.split}'; set "
                             "atlas.split to all, train, val or test with subjects in it")
        return subjects

    def folders(self, cohort: str) -> list[str]:
        """The atlas model's reconstruction folder of every phase of the cohort's atlas subjects."""
        model = self.settings.model
        cases = self.cohorts.cases(cohort, self.subjects(cohort))
        self.recon.require_cases(cohort, model, cases, "atlas.model")
        return [self.layout.path("recon_dir", cohort=cohort, method=model, subject=s, phase=p) for s, p in cases]

    def params(self, cohort: str) -> list[str]:
        """The reconstructed ``params.csv`` of every phase of the cohort's atlas subjects."""
        return [f"{folder}/params.csv" for folder in self.folders(cohort)]

    def params_inputs(self, cohort: str) -> list[str]:
        """What a job reading :meth:`params` names as its input."""
        return self.recon.consumed(cohort, self.settings.model, self.folders(cohort), ["params.csv"])

    def truth(self, cohort: str) -> list[str]:
        """The generator's truth JSONs of a synthetic cohort's atlas subjects (none for a sheet cohort)."""
        if self.cohorts.configured[cohort].synthetic is None:
            return []
        return [self.layout.path("synthetic_truth", cohort=cohort, subject=s) for s in self.subjects(cohort)]

    def outputs(self, cohort: str) -> list[str]:
        """Every atlas file of one cohort."""
        return [self.layout.path("atlas", cohort=cohort, name=name) for name in ATLAS_FILES]

    def cohort_atlases(self) -> list[str]:
        """The ``atlas.csv`` of every configured cohort, in config order (for the all-cohorts atlas)."""
        return [self.layout.path("atlas", cohort=c, name="atlas.csv") for c in self.cohorts.names]

    def all_cohorts_outputs(self) -> list[str]:
        """The all-cohorts atlas table and figure."""
        return [self.layout.path("atlas_all", name=name) for name in ALL_COHORTS_FILES]
