"""Planning of the staged (MSL) training: one job per stage, each reading the previous stage (rules/train.smk)."""

from __future__ import annotations

from ndm.anatomy import SURFACES
from ndm.workflow.cohort_set import CohortSet
from ndm.workflow.config import WorkflowConfig, require_model
from ndm.workflow.layout import Layout


class TrainingPlan:
    """Stage checkpoints and training inputs of each model."""

    def __init__(self, config: WorkflowConfig, cohorts: CohortSet, layout: Layout):
        self.config, self.cohorts, self.layout = config, cohorts, layout

    def stage_names(self, model: str) -> list[str]:
        """The MSL stages of ``model``, in order."""
        return [s.name for s in self.config.training_settings(model).stages]

    def stage_file(self, model: str, index: int, kind: str = "stage_checkpoint") -> str:
        """Stage ``index``'s checkpoint (``kind`` ``stage_checkpoint``) or its log (``stage_log``)."""
        return self.layout.path(kind, model=model, index=str(index), stage=self.stage_names(model)[index])

    def stage_files(self, model: str, kind: str = "stage_checkpoint") -> list[str]:
        """Every stage's checkpoint (or log, ``kind="stage_log"``) of ``model``, in order."""
        return [self.stage_file(model, i, kind) for i in range(len(self.stage_names(model)))]

    def inputs(self, model: str, split: str) -> list[str]:
        """Model inputs of every subject in ``split`` of the model's training cohorts, in its training phases."""
        phases = self.config.training_settings(model).phases
        files = []
        for cohort in self.cohorts.require(self.config.model_spec(model).cohorts, f"models.{model}.cohorts"):
            files += [self.layout.path("model_input", cohort=cohort, subject=s, phase=p)
                      for s, p in self.cohorts.cases(cohort, self.cohorts.subjects(cohort, split)) if p in phases]
        return files

    def augment_cases(self, model: str) -> list[dict[str, str]]:
        """With ``training.augment``: what re-slicing each training subject-phase reads (subject, phase, gt_dir,
        planes, inputs, frame), in the order of :meth:`inputs`; else nothing."""
        if not self.config.training_settings(model).augment:
            return []
        cases = []
        for cohort in self.cohorts.require(self.config.model_spec(model).cohorts, f"models.{model}.cohorts"):
            phases = self.config.training_settings(model).phases
            for s, p in self.cohorts.cases(cohort, self.cohorts.subjects(cohort, "train")):
                if p in phases:
                    at = {"cohort": cohort, "subject": s, "phase": p}
                    cases.append({"subject": s, "phase": p, "gt_dir": self.layout.path("gt_dir", **at),
                                  "planes": self.layout.path("planes", **at),
                                  "inputs": self.layout.path("model_input", **at),
                                  "frame": self.layout.path("input_frame", **at)})
        return cases

    def stage_inputs(self, model: str, index: int) -> dict[str, str | list[str]]:
        """Inputs of stage ``index``: the train and val inputs and, after the first stage, the previous one (at the
        first, ``training.init_from`` when set);
        with augmentation also the training subjects' ground-truth meshes, planes and frames."""
        inputs: dict[str, str | list[str]] = {"train": self.inputs(model, "train"), "val": self.inputs(model, "val")}
        if index > 0:
            inputs["previous"] = self.stage_file(model, index - 1)
        elif self.config.training_settings(model).init_from is not None:
            inputs["init"] = self.config.training_settings(model).init_from
        cases = self.augment_cases(model)
        if cases:
            inputs["augment"] = [f"{c['gt_dir']}/{s}.vtp" for c in cases for s in SURFACES] + \
                [c[k] for c in cases for k in ("planes", "frame")]
        return inputs

    def mrnet_inputs(self) -> dict[str, str | list[str]]:
        """MR-Net trains on the train/val splits of ``baselines.template_model``'s cohorts; its template is the
        primitive fitted to the first training subject-phase (``template_source``), as in the NDM paper."""
        model = require_model(self.config.template_model, self.config.models, "baselines.template_model")
        train = self.inputs(model, "train")
        if not train:
            raise ValueError(f"mrnet: model {model}'s cohorts have no training subject for its template")
        return {"train": train, "val": self.inputs(model, "val"), "template_source": train[0]}

    @property
    def gpus(self) -> int:
        """GPUs a training job asks for: 1 with ``device: cuda``, else 0."""
        return 1 if self.config.device == "cuda" else 0
