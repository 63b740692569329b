"""Snakemake adapter: the cohort's preparation summary table."""
from ndm.anatomy import LabelMap
from ndm.logs import job_log
from ndm.prepare.summary import preparation_table

with job_log(snakemake.log[0]):
    preparation_table(snakemake.params.table, LabelMap.from_mapping(snakemake.params.labels) if snakemake.params.labels else None,
                      snakemake.input.points, snakemake.output.table)
