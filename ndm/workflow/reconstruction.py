"""Planning of inference (rules/reconstruct.smk) and of the baselines (rules/baselines.smk).

One ``reconstruct`` job per (cohort, method) loads the checkpoint once for all its subject-phases and writes
the folder ``{results}/{cohort}/recon/{method}/`` (one subfolder per subject and phase); each baseline
(:data:`BASELINES`) likewise, one job per cohort. Methods in ``reconstruct.models`` reconstruct every subject
(the atlas needs them); the others the evaluation split only.
"""

from __future__ import annotations

from typing import Any

from ndm.anatomy import SURFACES
from ndm.workflow.cohort_set import CohortSet, name_pattern
from ndm.workflow.config import Method, WorkflowConfig, require_model
from ndm.workflow.layout import Layout

TEMPLATE_FILES = [f"{s}.vtp" for s in SURFACES] + ["frame.json"]
"""What the template baseline reads of each training reconstruction."""

BASELINES = ("template", "fit", "mrnet")
"""The baselines of rules/baselines.smk: one job per cohort each, writing the same folder layout as ``reconstruct``."""


class ReconstructionPlan:
    """Cases, inputs and output folders of the ``reconstruct`` rule; what its consumers name as input."""

    def __init__(self, config: WorkflowConfig, cohorts: CohortSet, layout: Layout):
        self.config, self.cohorts, self.layout = config, cohorts, layout

    @property
    def method_pattern(self) -> str:
        """A wildcard constraint matching the ``reconstruct`` rule's methods."""
        return name_pattern(list(self.config.methods))

    def method(self, name: str) -> Method:
        """The method ``name`` (a model, or a ``reconstruct.refined`` entry)."""
        if name not in self.config.methods:
            raise ValueError(f"method '{name}' is neither under models: nor reconstruct.refined: "
                             f"({', '.join(self.config.methods)})")
        return self.config.methods[name]

    def cases(self, cohort: str, method: str) -> list[tuple[str, str]]:
        """(subject, phase) pairs that ``method`` reconstructs in ``cohort``."""
        return self.cohorts.cases(cohort, self.cohorts.subjects(cohort, self._split(method)))

    def _split(self, method: str) -> str:
        """The split ``method`` reconstructs: ``all`` for the methods of ``reconstruct.models``."""
        return "all" if method in self.config.reconstruct_all else self.config.evaluate.split

    def clouds(self, cohort: str, method: str) -> dict[str, list[str]]:
        """Clouds (``points``) and planes of every case of ``method``, in the order of :meth:`cases`."""
        cases = self.cases(cohort, method)
        return {"points": [self.layout.path("points", cohort=cohort, subject=s, phase=p) for s, p in cases],
                "planes": [self.layout.path("planes", cohort=cohort, subject=s, phase=p) for s, p in cases]}

    def checkpoint(self, model: str) -> str:
        """The model file of ``model``: a pretrained model's ``checkpoint``, else what its training writes."""
        spec = self.config.model_spec(model)
        return spec.checkpoint if spec.pretrained else self.layout.path("model", model=model)

    def inputs(self, cohort: str, method: str) -> dict[str, str | list[str]]:
        """Clouds and planes of every case, and the checkpoint of the method's model."""
        return {**self.clouds(cohort, method), "model": self.checkpoint(self.method(method).model)}

    def method_spec(self, method: str, key: str) -> dict[str, Any]:
        """How ``ndm.methods.runner`` builds ``method`` (a model, a refined method or a baseline); an unknown
        name is a one-line ``ValueError`` naming config ``key``."""
        config = self.config
        if method in config.methods:
            spec = config.methods[method]
            return {"kind": "model", "checkpoint": self.checkpoint(spec.model),
                    "refine": spec.refine_params, "seed": config.seed}
        if method == "template":
            return {"kind": "template", "template": self.layout.path("template"), "extent": config.extent}
        if method == "mrnet":
            return {"kind": "mrnet", "checkpoint": self.layout.path("mrnet_model"), "seed": config.seed}
        if method == "fit":
            return {"kind": "fit", "model_config": dict(config.model), "fit": dict(config.fit), "extent": config.extent}
        raise ValueError(f"{key}: '{method}' is neither a model, a refined method nor one of {', '.join(BASELINES)}")

    def baseline_runtime(self, cohort: str, method: str) -> int:
        """Minutes of one baseline job: 5 + 1 per 5 planned cases (fit, template: about 5 s each), MR-Net 1 per 10."""
        n = self.cohorts.planned_count(cohort, self._split(method))
        return 5 + n // (10 if method == "mrnet" else 5)

    def out_dirs(self, cohort: str, method: str) -> list[str]:
        """One output folder per case, in the order of :meth:`cases`."""
        return [self.layout.path("recon_dir", cohort=cohort, method=method, subject=s, phase=p)
                for s, p in self.cases(cohort, method)]

    def runtime(self, cohort: str, method: str) -> int:
        """Minutes: 5 + 1 per 10 planned cases (before input QC), or 1 per case with test-time refinement."""
        n = self.cohorts.planned_count(cohort, self._split(method))
        return 5 + (n if self.method(method).refine is not None else n // 10)

    def folder(self, cohort: str, method: str) -> str:
        """The folder one ``reconstruct`` job writes."""
        return self.layout.path("recon_method", cohort=cohort, method=method)

    def outputs(self, cohort: str) -> list[str]:
        """The reconstruction folders of ``cohort`` by every model the ``atlas`` target trains (with cases)."""
        return [self.folder(cohort, m) for m in self.config.main_models if self.cases(cohort, m)]

    def consumed(self, cohort: str, method: str, folders: list[str], names: list[str]) -> list[str]:
        """What a job reading ``names`` in ``folders`` (recon folders of ``method``) names as its input.

        A method of the ``reconstruct`` rule or a baseline: its job's one output folder; reconstructions made
        elsewhere: each file. No folders: nothing.
        """
        if folders and (method in self.config.methods or method in BASELINES):
            return [self.folder(cohort, method)]
        return [f"{folder}/{name}" for folder in folders for name in names]

    def require_cases(self, cohort: str, method: str, cases: list[tuple[str, str]], key: str) -> None:
        """Raise a one-line ``ValueError`` naming config ``key`` unless ``method`` reconstructs every one of
        ``cases`` in ``cohort``."""
        missing = sorted(set(cases) - set(self.cases(cohort, method)))
        if missing:
            raise ValueError(f"{key} '{method}' reconstructs only the {self.config.evaluate.split} split of cohort "
                             f"{cohort}, not {missing[0][0]}; add it to reconstruct.models")

    def template_sources(self) -> dict[str, list[str]]:
        """The template model's reconstructions of the train split of its training cohorts.

        ``folders``: one per subject-phase, sorted; ``inputs``: what the ``template_build`` job names as input.
        """
        key = "baselines.template_model"
        model = require_model(self.config.template_model, self.config.models, key)
        folders, inputs = [], []
        for cohort in self.cohorts.require(self.config.model_spec(model).cohorts, f"models.{model}.cohorts"):
            cases = self.cohorts.cases(cohort, self.cohorts.subjects(cohort, "train"))
            self.require_cases(cohort, model, cases, key)
            cohort_folders = [self.layout.path("recon_dir", cohort=cohort, method=model, subject=s, phase=p)
                              for s, p in cases]
            folders += cohort_folders
            inputs += self.consumed(cohort, model, cohort_folders, TEMPLATE_FILES)
        return {"folders": sorted(set(folders)), "inputs": inputs}
