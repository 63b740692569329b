"""Snakemake adapter: one cohort's summary.md (with the generator's truth for synthetic cohorts)."""
from ndm.atlas.summary import write_summary
from ndm.logs import job_log

with job_log(snakemake.log[0]):
    write_summary(snakemake.input.parameters, snakemake.input.atlas, snakemake.input.contraction,
                  snakemake.output.md, snakemake.wildcards.cohort, snakemake.params.model, snakemake.params.split,
                  list(snakemake.input.truth), snakemake.input.qc)
