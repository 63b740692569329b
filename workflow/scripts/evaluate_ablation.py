"""Snakemake adapter: the cohort's ablation table from the variants' per-subject metrics."""
from ndm.evaluate.tables import write_ablation_table
from ndm.logs import job_log

with job_log(snakemake.log[0]):
    write_ablation_table(list(snakemake.input.metrics), list(snakemake.params.variants), snakemake.output.table,
                         snakemake.output.markdown,
                         title=f"Ablation ({snakemake.wildcards.cohort}, {snakemake.params.split} split)")
