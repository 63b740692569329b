"""Snakemake adapter: generate one synthetic subject (ED and ES masks and its truth JSON), named as planned, and
prepare both phases from the masks just written (ground truth, sparse cloud, model inputs)."""
from pathlib import Path

from ndm.anatomy import PHASES, LabelMap
from ndm.logs import job_log
from ndm.prepare.pipeline import PreparedPaths, prepare_subject
from ndm.prepare.synthetic import generate_planned_subject, write_subject

with job_log(snakemake.log[0]) as log:
    labels = LabelMap.from_mapping(snakemake.params.labels)
    subject = generate_planned_subject(snakemake.wildcards.subject, snakemake.params.seed, snakemake.params.settings,
                                       labels)
    masks = write_subject(subject, Path(snakemake.params.out_dir))
    log.info("wrote %s", subject.subject)
    for i, phase in enumerate(PHASES):
        prepare_subject(masks[phase], labels, PreparedPaths.of_phase(snakemake.output, i), snakemake.params.slicing,
                        snakemake.params.normalisation, snakemake.params.seed, (subject.subject, phase))
