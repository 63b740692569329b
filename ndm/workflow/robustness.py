"""Planning of the robustness study (rules/robustness.smk): the test split re-sliced per acquisition level.

Per cohort and level one ``robustness_slice`` job slices every evaluated subject-phase; per cohort and method
one ``robustness_method`` job reconstructs every level (the model loaded once) and measures it; then one table
and one figure per cohort. Levels: ``ndm.evaluate.robustness.default_levels``.
"""

from __future__ import annotations

from typing import Any

from ndm.evaluate.robustness import RobustnessLevel, default_levels
from ndm.workflow.cohort_set import name_pattern
from ndm.workflow.config import WorkflowConfig
from ndm.workflow.evaluation import EvaluationPlan, surfaces_of
from ndm.workflow.layout import Layout

ROBUSTNESS_OUTPUTS = (("table", "robustness.csv"), ("figure", "robustness.png"))


class RobustnessPlan:
    """Levels, cohorts, methods and the inputs of every robustness rule."""

    def __init__(self, config: WorkflowConfig, layout: Layout, evaluation: EvaluationPlan):
        self.config, self.layout, self.evaluation = config, layout, evaluation
        self.levels: list[RobustnessLevel] = default_levels()

    @property
    def level_pattern(self) -> str:
        """A wildcard constraint matching the level names."""
        return name_pattern([lv.name for lv in self.levels])

    def level(self, name: str) -> RobustnessLevel:
        """The level called ``name`` (e.g. ``shift_sd_mm-2``)."""
        return next(lv for lv in self.levels if lv.name == name)

    def cohort_names(self) -> list[str]:
        """``robustness.cohorts`` (default: the evaluated cohorts), cohorts with ground truth only."""
        listed = self.config.robustness.cohorts
        return [c for c in self.evaluation.cohort_names() if listed is None or c in listed]

    def methods(self) -> tuple[str, ...]:
        """``robustness.methods`` (default: ``evaluate.methods``)."""
        return self.config.robustness.methods or self.config.evaluate.methods

    def cases(self, cohort: str) -> list[dict[str, str]]:
        """The evaluated subject-phases: subject, phase, mask and gt_dir."""
        return [{k: c[k] for k in ("subject", "phase", "mask", "gt_dir")} for c in self.evaluation.cases(cohort)]

    def slice_inputs(self, cohort: str) -> list[str]:
        """The label maps every level slices."""
        return sorted({c["mask"] for c in self.cases(cohort)})

    def points_dirs(self, cohort: str) -> dict[str, str]:
        """Level name -> the folder of its clouds."""
        return {lv.name: self.layout.path("robustness_points", cohort=cohort, level=lv.name) for lv in self.levels}

    def method_spec(self, method: str) -> dict[str, Any]:
        """How ``ndm.methods.runner`` builds ``method``: a model (checkpoint, refinement) or a baseline."""
        return self.evaluation.recon.method_spec(method, "robustness.methods")

    def method_inputs(self, cohort: str, method: str) -> dict[str, list[str]]:
        """Every level's clouds, the ground truth, and the checkpoint or template the method reads."""
        spec = self.method_spec(method)
        extra = [spec[k] for k in ("checkpoint", "template") if k in spec]  # what the method's runner loads
        return {"points": list(self.points_dirs(cohort).values()),
                "gt": surfaces_of([c["gt_dir"] for c in self.cases(cohort)]), "extra": extra}

    def slice_runtime(self, cohort: str) -> int:
        """Minutes for slicing one level: 5 + 1 per 10 planned cases."""
        return 5 + self.evaluation.planned_case_count(cohort) // 10

    def method_runtime(self, cohort: str, method: str) -> int:
        """Minutes: 10 + per level and case 1 for fitting or refinement, else 1 per 10."""
        n = len(self.levels) * self.evaluation.planned_case_count(cohort)
        slow = method == "fit" or self.method_spec(method).get("refine", {}).get("steps", 0)
        return 10 + (n if slow else n // 10)

    def rows(self, cohort: str) -> list[str]:
        """The per-method row tables of ``cohort``."""
        return [self.layout.path("robustness_rows", cohort=cohort, method=m) for m in self.methods()]

    def outputs(self, cohort: str) -> list[str]:
        """The robustness table and figure of ``cohort``."""
        return [self.layout.path(kind, cohort=cohort, name=name) for kind, name in ROBUSTNESS_OUTPUTS]
