"""The workflow plan: the typed config, the cohorts, and every stage's planning, in one object the rules call.

``rules/common.smk`` builds it once (``PLAN = WorkflowPlan.from_config(config, qc_table=...)``); each rule's
input functions and parameters are one call into it. Targets (``prepare``, ``evaluate``, ``ablation``,
``atlas``, ``cycle``) get one input function per target cohort, so each cohort's files wait only for its own input QC.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from ndm.cohorts import load_cohorts, selected_cohorts
from ndm.workflow.atlas import AtlasPlan
from ndm.workflow.cohort_set import CohortSet
from ndm.workflow.config import WorkflowConfig
from ndm.workflow.cycle import CyclePlan
from ndm.workflow.evaluation import EvaluationPlan
from ndm.workflow.fidelity import FidelityPlan
from ndm.workflow.layout import Layout
from ndm.workflow.preparation import PreparationPlan
from ndm.workflow.reconstruction import ReconstructionPlan
from ndm.workflow.robustness import RobustnessPlan
from ndm.workflow.training import TrainingPlan

TARGETS = ("prepare", "evaluate", "ablation", "robustness", "atlas", "cycle")

TargetInput = Callable[[Any], list[str]]
"""An input function of a target rule (Snakemake passes the wildcards, which targets do not use)."""


class WorkflowPlan:
    """Everything the rules plan, built from the config dict.

    Attributes:
        config: the typed config.
        layout: every output path.
        cohorts: the configured cohorts, and each after input QC.
        prepare, train, recon, evaluation, fidelity, robustness, atlas, cycle: the planning of each stage.
    """

    def __init__(self, config: WorkflowConfig, cohorts: CohortSet):
        self.config, self.cohorts = config, cohorts
        self.layout = layout = Layout(config.results, config.logs, config.benchmarks)
        self.prepare = PreparationPlan(config, cohorts, layout)
        self.train = TrainingPlan(config, cohorts, layout)
        self.recon = ReconstructionPlan(config, cohorts, layout)
        self.evaluation = EvaluationPlan(config, cohorts, layout, self.recon)
        self.fidelity = FidelityPlan(config, cohorts, layout, self.recon)
        self.robustness = RobustnessPlan(config, layout, self.evaluation)
        self.atlas = AtlasPlan(config, cohorts, layout, self.recon)
        self.cycle = CyclePlan(config, cohorts, layout, self.recon)

    @classmethod
    def from_config(cls, config: Mapping[str, Any], qc_table: Callable[[str], str] | None = None) -> "WorkflowPlan":
        """The plan of ``config`` (the Snakemake config dict).

        Args:
            config: the merged config (schema-checked).
            qc_table: cohort -> path of its QC table once written; default: the layout's ``qc.csv`` path (the
                workflow passes the input-QC checkpoint, so that stages wait for it).
        """
        typed = WorkflowConfig.from_dict(config)
        configured = load_cohorts({**config, "cohorts_only": []}, typed.results)
        table = qc_table or (lambda cohort: Layout(typed.results).path("qc_table", cohort=cohort))
        return cls(typed, CohortSet(configured, selected_cohorts(config), table))

    def cohort_files(self, target: str, cohort: str) -> list[str]:
        """The files target ``target`` needs of one target cohort."""
        if target == "prepare":
            return self.prepare.outputs(cohort)
        if target == "ablation":
            return self.evaluation.ablation_outputs(cohort) if cohort in self.cohorts.targets_with_masks() else []
        if target == "robustness":
            return self.robustness.outputs(cohort) if cohort in self.robustness.cohort_names() else []
        if target == "evaluate":
            files = self.evaluation.outputs(cohort) if cohort in self.evaluation.cohort_names() else []
            return files if self.cohorts.configured[cohort].has_masks else self.fidelity.outputs(cohort)
        if target == "cycle":
            return self.cycle.outputs(cohort)
        if target == "atlas":  # everything a cohort has, its whole cycles (`cycle.sheets`) included
            return (self.cohort_files("prepare", cohort) + self.recon.outputs(cohort) + self.atlas.outputs(cohort)
                    + self.cohort_files("evaluate", cohort) + self.cycle.outputs(cohort))
        raise ValueError(f"unknown target '{target}'; use {', '.join(TARGETS)}")

    def shared_files(self, target: str) -> list[str]:
        """The files target ``target`` needs beyond its cohorts' (``atlas``: trained models, all-cohorts atlas)."""
        if target == "atlas":
            return [self.layout.path("model", model=m) for m in self.config.main_models] + \
                self.atlas.all_cohorts_outputs()
        return []

    def target_files(self, target: str) -> list[str]:
        """Every file of ``target`` (reads the QC tables of sheet cohorts: call it once input QC has run)."""
        return [f for c in self.cohorts.targets for f in self.cohort_files(target, c)] + self.shared_files(target)

    def target_inputs(self, target: str) -> list[str | TargetInput]:
        """The input of target rule ``target``: one input function per target cohort, then the shared files."""
        return [self._deferred(target, c) for c in self.cohorts.targets] + self.shared_files(target)

    def _deferred(self, target: str, cohort: str) -> TargetInput:
        """An input function listing ``target``'s files of ``cohort`` when Snakemake evaluates it."""
        def files(_wildcards: Any) -> list[str]:
            return self.cohort_files(target, cohort)
        return files
