"""Snakemake adapter: generate one synthetic subject (ED and ES masks and its truth JSON), named as planned."""
from pathlib import Path

from ndm.anatomy import LabelMap
from ndm.logs import job_log
from ndm.prepare.synthetic import generate_planned_subject, write_subject

with job_log(snakemake.log[0]) as log:
    subject = generate_planned_subject(snakemake.wildcards.subject, snakemake.params.seed, snakemake.params.settings,
                                       LabelMap.from_mapping(snakemake.params.labels))
    write_subject(subject, Path(snakemake.params.out_dir))
    log.info("wrote %s", subject.subject)
