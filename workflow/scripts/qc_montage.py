"""Snakemake adapter: the cohort's QC montage."""
from ndm.logs import job_log
from ndm.prepare.qc import montage

with job_log(snakemake.log[0]):
    montage(list(snakemake.input), snakemake.output.png)
