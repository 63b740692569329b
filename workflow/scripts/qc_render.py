"""Snakemake adapter: QC picture of one subject and phase."""
from pathlib import Path

from ndm.logs import job_log
from ndm.prepare.qc import render_subject

with job_log(snakemake.log[0]):
    render_subject(Path(snakemake.input.gt[0]).parent, snakemake.input.points, snakemake.input.planes,
                   snakemake.output.png, title=f"{snakemake.wildcards.subject} {snakemake.wildcards.phase}")
