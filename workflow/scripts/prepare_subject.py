"""Snakemake adapter: prepare the phase of one subject-phase of a mask sheet (ground truth, sparse cloud, model
inputs)."""
from ndm.anatomy import LabelMap
from ndm.logs import job_log
from ndm.prepare.pipeline import PreparedPaths, prepare_subject

with job_log(snakemake.log[0]):
    prepare_subject(snakemake.input.masks[0], LabelMap.from_mapping(snakemake.params.labels),
                    PreparedPaths.of_phase(snakemake.output, 0), snakemake.params.slicing,
                    snakemake.params.normalisation, snakemake.params.seed,
                    (snakemake.wildcards.subject, snakemake.wildcards.phase))
