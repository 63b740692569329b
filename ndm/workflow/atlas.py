"""Planning of the population atlas of the parameter functions (rules/atlas.smk): per cohort, then all cohorts."""

from __future__ import annotations

from ndm.anatomy import SURFACES
from ndm.workflow.cohort_set import CohortSet
from ndm.workflow.config import WorkflowConfig
from ndm.workflow.layout import Layout
from ndm.workflow.reconstruction import ReconstructionPlan

ATLAS_FILES = ("atlas.csv", "parameters.csv", "contraction.csv", "fig8.png", "fig8.pdf", "fig8_rv.png", "fig8_groups.png",
               "mean_ED.vtp", "mean_ES.vtp", "mean_shape.png", "summary.md")
MESH_FILES = tuple(f"{s}.vtp" for s in SURFACES)
"""What the all-cohorts summary reads of each atlas reconstruction (the capped-mesh volumes)."""
ALL_COHORTS_FILES = ("atlas.csv", "fig8_cohorts.png", "summary.md")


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

    def method(self, cohort: str) -> str:
        """The atlas method of ``cohort`` (``atlas.models``, else ``atlas.model``)."""
        return self.settings.method(cohort)

    def cases(self, cohort: str) -> list[tuple[str, str]]:
        """(subject, phase) of every phase of the cohort's atlas subjects."""
        return self.cohorts.cases(cohort, self.subjects(cohort))

    def folders(self, cohort: str) -> list[str]:
        """The atlas method's reconstruction folder of every phase of the cohort's atlas subjects."""
        method = self.method(cohort)
        cases = self.cases(cohort)
        key = f"atlas.models.{cohort}" if cohort in self.settings.models else "atlas.model"
        self.recon.require_cases(cohort, method, cases, key)
        return [self.layout.path("recon_dir", cohort=cohort, method=method, subject=s, phase=p) for s, p in cases]

    def params(self, cohort: str) -> list[str]:
        """The reconstructed ``params.csv`` of every phase of the cohort's atlas subjects."""
        return [f"{folder}/params.csv" for folder in self.folders(cohort)]

    def params_inputs(self, cohort: str) -> list[str]:
        """What a job reading :meth:`params` names as its input."""
        return self.recon.consumed(cohort, self.method(cohort), self.folders(cohort), ["params.csv"])

    def truth(self, cohort: str) -> list[str]:
        """The generator's truth JSONs of a synthetic cohort's atlas subjects (none for a sheet cohort)."""
        if self.cohorts.configured[cohort].synthetic is None:
            return []
        return [self.layout.path("synthetic_truth", cohort=cohort, subject=s) for s in self.subjects(cohort)]

    def outputs(self, cohort: str) -> list[str]:
        """Every atlas file of one cohort."""
        return [self.layout.path("atlas", cohort=cohort, name=name) for name in ATLAS_FILES]

    def all_cohorts_entries(self) -> list[dict]:
        """One dict per configured cohort for :class:`ndm.atlas.compare.CohortAtlas`: name, parameters,
        recon_dirs ((subject, phase) -> folder, as a list of [subject, phase, folder]), group (``atlas.groups``)
        and the truths that pick the group's subjects."""
        self.cohorts.require(list(self.settings.groups), "atlas.groups")
        entries = []
        for cohort in self.cohorts.names:
            group = self.settings.groups.get(cohort)
            entries.append({"name": cohort, "parameters": self.layout.path("atlas", cohort=cohort, name="parameters.csv"),
                            "recon_dirs": [[s, p, f] for (s, p), f in zip(self.cases(cohort), self.folders(cohort))],
                            "group": group, "truths": self.truth(cohort) if group else []})
        return entries

    def all_cohorts_inputs(self) -> list[str]:
        """Every cohort's ``parameters.csv``, its atlas reconstructions (meshes) and the truths of a group."""
        files = []
        for entry in self.all_cohorts_entries():
            files += [entry["parameters"], *entry["truths"]]
            files += self.recon.consumed(entry["name"], self.method(entry["name"]),
                                         [f for _, _, f in entry["recon_dirs"]], list(MESH_FILES))
        return files

    def all_cohorts_outputs(self) -> list[str]:
        """The all-cohorts atlas table and figure."""
        return [self.layout.path("atlas_all", name=name) for name in ALL_COHORTS_FILES]
