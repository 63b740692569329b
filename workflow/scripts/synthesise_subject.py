"""Snakemake adapter: generate one synthetic subject (ED + ES masks and its truth JSON)."""
from pathlib import Path

from ndm.anatomy import LabelMap
from ndm.logs import job_log
from ndm.prepare.synthetic import generate_subject, write_subject

with job_log(snakemake.log[0]) as log:
    settings = snakemake.params.settings
    index = int(snakemake.wildcards.subject.split("-")[-1])
    subject = generate_subject(index, snakemake.params.seed, settings.get("population", "normal"),
                               LabelMap.from_mapping(snakemake.params.labels), settings.get("overrides"))
    write_subject(subject, Path(snakemake.params.out_dir))
    log.info("wrote %s", subject.subject)
