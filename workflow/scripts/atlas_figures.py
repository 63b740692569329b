"""Snakemake adapter: one cohort's Fig. 8 (LV, png + pdf), its RV counterpart and its clinical groups overlaid."""
import pandas as pd

from ndm.atlas.aggregate import subject_groups
from ndm.atlas.plots import fig8, fig8_groups, fig8_rv
from ndm.atlas.summary import read_truth
from ndm.logs import job_log

with job_log(snakemake.log[0]) as log:
    atlas = pd.read_csv(snakemake.input.atlas)
    cohort = snakemake.wildcards.cohort
    fig8(atlas, snakemake.output.png, snakemake.output.pdf,
         title=f"Cohort {cohort}: parameter functions of the LV (mean ± SD)")
    fig8_rv(atlas, snakemake.output.rv, title=f"Cohort {cohort}: parameter functions of the RV endocardium (mean ± SD)")
    long = pd.read_csv(snakemake.input.parameters, dtype={"subject": str})
    subjects = long["subject"].unique()
    groups = subject_groups(read_truth(snakemake.input.truth, subjects), subjects, cohort)
    log.info("groups: %s", pd.Series(groups).value_counts().to_dict())
    fig8_groups(long, groups, snakemake.output.groups)
