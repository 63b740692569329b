"""Snakemake adapter: every cohort's atlas stacked (atlas.csv with a cohort column) and overlaid (figure)."""
from ndm.atlas.aggregate import stack_cohorts, write_csv
from ndm.atlas.plots import fig8_cohorts
from ndm.logs import job_log

with job_log(snakemake.log[0]) as log:
    atlases = dict(zip(snakemake.params.cohorts, snakemake.input.atlases))
    log.info("cohorts %s", list(atlases))
    stacked = stack_cohorts(atlases)
    write_csv(snakemake.output.atlas, stacked)
    fig8_cohorts(stacked, snakemake.output.png)
