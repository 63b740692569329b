"""Planning of whole cycles (rules/cycle.smk): every frame of a contour series listed in a cycle sheet
(``cycle.sheets``) is imported (one job per frame), reconstructed by ``cycle.method`` (one job per subject, the
model loaded once, so vertex k is the same (u, v) in every frame) and measured (volume-time curves, ED and ES
from the LV curve, parameter functions over time) into ``{results}/{cohort}/cycle/{subject}/``."""

from __future__ import annotations

from functools import cached_property

import pandas as pd

from ndm.cohorts import read_cycle_sheet
from ndm.cycle.curve import frame_name
from ndm.workflow.cohort_set import CohortSet
from ndm.workflow.config import WorkflowConfig
from ndm.workflow.layout import Layout
from ndm.workflow.reconstruction import ReconstructionPlan

CYCLE_FILES = ("volumes.csv", "volumes.png", "phases.json", "parameters.csv", "parameters.png")


class CyclePlan:
    """Cohorts, subjects and frames of the cycle sheets, and the files of every cycle rule."""

    def __init__(self, config: WorkflowConfig, cohorts: CohortSet, layout: Layout, recon: ReconstructionPlan):
        self.config, self.cohorts, self.layout, self.recon = config, cohorts, layout, recon
        self.settings = config.cycle

    @cached_property
    def sheets(self) -> dict[str, pd.DataFrame]:
        """cohort -> its cycle sheet (read once); each cohort a configured contour cohort, else one line."""
        names = self.cohorts.require(list(self.settings.sheets), "cycle.sheets")
        wrong = [n for n in names if self.cohorts.configured[n].kind != "contours"]
        if wrong:
            raise ValueError(f"cycle.sheets names cohort {wrong[0]}, which is not a contour cohort (type: contours)")
        return {n: read_cycle_sheet(self.settings.sheets[n]) for n in names}

    @property
    def method(self) -> str:
        """``cycle.method``, the method that reconstructs every frame."""
        return self.settings.method

    def subjects(self, cohort: str) -> list[str]:
        """Subjects with a cycle in ``cohort`` (none when it has no cycle sheet), sorted."""
        sheet = self.sheets.get(cohort)
        return [] if sheet is None else sorted(sheet["subject"].unique())

    def frames(self, cohort: str, subject: str) -> list[int]:
        """The frames of one subject's cycle, in time order."""
        sheet = self.sheets[cohort]
        return sorted(sheet.loc[sheet["subject"] == subject, "frame"].tolist())

    def import_files(self, cohort: str, subject: str, frame: str) -> dict[str, str]:
        """The guide-point and slice files of one frame (``frame`` as in its folder name, e.g. ``009``)."""
        sheet = self.sheets[cohort]
        row = sheet[(sheet["subject"] == subject) & (sheet["frame"] == int(frame))]
        if row.empty:
            raise ValueError(f"cycle sheet of cohort {cohort} has no subject {subject} frame {frame}")
        return {"gp": str(row["gp"].iloc[0]), "slices": str(row["slices"].iloc[0])}

    def _where(self, cohort: str, subject: str) -> list[dict[str, str]]:
        return [{"cohort": cohort, "subject": subject, "frame": frame_name(f)} for f in self.frames(cohort, subject)]

    def recon_inputs(self, cohort: str, subject: str) -> dict[str, str | list[str]]:
        """Clouds and planes of every frame, and the checkpoint of the method's model."""
        where = self._where(cohort, subject)
        return {"points": [self.layout.path("cycle_points", **w) for w in where],
                "planes": [self.layout.path("cycle_planes", **w) for w in where],
                "model": self.recon.checkpoint(self.recon.method(self.method).model)}

    def recon_dirs(self, cohort: str, subject: str) -> list[str]:
        """One reconstruction folder per frame, in time order."""
        return [self.layout.path("cycle_recon_dir", method=self.method, **w) for w in self._where(cohort, subject)]

    def recon_folder(self, cohort: str, subject: str) -> str:
        """The folder the ``cycle_reconstruct`` job writes."""
        return self.layout.path("cycle_recon", cohort=cohort, subject=subject, method=self.method)

    def runtime(self, cohort: str, subject: str) -> int:
        """Minutes: as the ``reconstruct`` rule for the same number of cases."""
        n = len(self.frames(cohort, subject))
        return 5 + (n if self.recon.method(self.method).refine is not None else n // 10)

    def outputs(self, cohort: str) -> list[str]:
        """Every cycle file of ``cohort``'s subjects."""
        return [self.layout.path("cycle_file", cohort=cohort, subject=s, name=n)
                for s in self.subjects(cohort) for n in CYCLE_FILES]
