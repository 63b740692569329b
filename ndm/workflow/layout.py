"""Every file and folder the workflow writes under the results folder, as one table of path patterns.

The rules take their output patterns from here (wildcards left in braces) and the planning functions fill the
same patterns in, so a path is spelt once.
"""

from __future__ import annotations

from dataclasses import dataclass

from ndm.cohorts import SYNTHETIC_MASK

PATTERNS: dict[str, str] = {
    # synthesis (rules/synthetic.smk)
    "synthetic_data": "{results}/{cohort}/data",
    "synthetic_mask": SYNTHETIC_MASK,
    "synthetic_truth": "{results}/{cohort}/data/truth/{subject}.json",
    # input QC and preparation (rules/prepare.smk)
    "qc_table": "{results}/{cohort}/qc.csv",
    "qc_cache": "{results}/{cohort}/qc/verdicts.json",
    "qc_subjects": "{results}/{cohort}/qc/subjects",
    "qc_montage": "{results}/{cohort}/qc/montage.png",
    "gt_dir": "{results}/{cohort}/gt/{subject}/{phase}",
    "gt_surface": "{results}/{cohort}/gt/{subject}/{phase}/{surface}.vtp",
    "points": "{results}/{cohort}/points/{subject}/{phase}/points.csv",
    "planes": "{results}/{cohort}/points/{subject}/{phase}/planes.json",
    "landmarks": "{results}/{cohort}/points/{subject}/{phase}/landmarks.csv",
    "model_input": "{results}/{cohort}/inputs/{subject}/{phase}/input.npz",
    "input_frame": "{results}/{cohort}/inputs/{subject}/{phase}/frame.json",
    # training (rules/train.smk)
    "stage_checkpoint": "{results}/models/{model}/stages/{index}_{stage}.pt",
    "stage_log": "{results}/models/{model}/stages/{index}_{stage}.csv",
    "model": "{results}/models/{model}/model.pt",
    "training_log": "{results}/models/{model}/training_log.csv",
    "loss_curve": "{results}/models/{model}/loss_curve.png",
    # reconstructions and baselines (rules/reconstruct.smk, rules/baselines.smk)
    "recon_method": "{results}/{cohort}/recon/{method}",
    "recon_dir": "{results}/{cohort}/recon/{method}/{subject}/{phase}",
    "recon_file": "{results}/{cohort}/recon/{method}/{subject}/{phase}/{name}",
    "template": "{results}/models/template/template.npz",
    "mrnet_model": "{results}/models/mrnet/model.pt",
    "mrnet_log": "{results}/models/mrnet/training_log.csv",
    # evaluation, fidelity, atlas (rules/evaluate.smk, rules/contours.smk, rules/atlas.smk)
    "eval_table": "{results}/{cohort}/eval/{method}/{name}.csv",
    "table": "{results}/{cohort}/tables/{name}",
    "figure": "{results}/{cohort}/figures/{name}",
    "atlas": "{results}/{cohort}/atlas/{name}",
    "atlas_all": "{results}/atlas/{name}",
    # whole cycles of contour series (rules/cycle.smk)
    "cycle_points": "{results}/{cohort}/cycle/{subject}/points/{frame}/points.csv",
    "cycle_planes": "{results}/{cohort}/cycle/{subject}/points/{frame}/planes.json",
    "cycle_landmarks": "{results}/{cohort}/cycle/{subject}/points/{frame}/landmarks.csv",
    "cycle_recon": "{results}/{cohort}/cycle/{subject}/recon/{method}",
    "cycle_recon_dir": "{results}/{cohort}/cycle/{subject}/recon/{method}/{frame}",
    "cycle_file": "{results}/{cohort}/cycle/{subject}/{name}",
    # robustness study (rules/robustness.smk)
    "robustness_points": "{results}/{cohort}/robustness/{level}/points",
    "robustness_recon": "{results}/{cohort}/robustness/recon/{method}",
    "robustness_rows": "{results}/{cohort}/robustness/{method}.csv",
}


class _KeepMissing(dict):
    """Format mapping that leaves a field it does not know as ``{field}`` (a Snakemake wildcard)."""

    def __missing__(self, key: str) -> str:
        return "{" + key + "}"


@dataclass(frozen=True)
class Layout:
    """The paths of one run: its results folder, and where its job logs and benchmark files go."""

    results: str
    logs: str = "logs"
    benchmarks: str = "benchmarks"

    def path(self, pattern: str, /, **fields: str) -> str:
        """Pattern ``pattern`` (a key of :data:`PATTERNS`) with ``fields`` filled in; the others stay wildcards.

        >>> Layout("results").path("points", cohort="c")
        'results/c/points/{subject}/{phase}/points.csv'
        """
        return PATTERNS[pattern].format_map(_KeepMissing(fields, results=self.results))

    def log(self, rule: str, stem: str) -> str:
        """The log file of one job of ``rule``: ``{logs}/{rule}/{stem}.log`` (``stem`` may hold wildcards)."""
        return f"{self.logs}/{rule}/{stem}.log"

    def benchmark(self, rule: str, stem: str) -> str:
        """The Snakemake benchmark file of one job of ``rule``: ``{benchmarks}/{rule}/{stem}.tsv``."""
        return f"{self.benchmarks}/{rule}/{stem}.tsv"
