"""Snakemake adapter: prepare the phases of one subject (ground truth, sparse cloud, model inputs per phase)."""
from pathlib import Path

from ndm.anatomy import SURFACES, LabelMap
from ndm.logs import job_log
from ndm.prepare.pipeline import PreparedPaths, prepare_subject

with job_log(snakemake.log[0]):
    out = snakemake.output
    for i, phase in enumerate(snakemake.params.phases):
        prepare_subject(snakemake.input.masks[i], LabelMap.from_mapping(snakemake.params.labels),
                        PreparedPaths(Path(out.gt[i * len(SURFACES)]).parent, Path(out.points[i]),
                                      Path(out.planes[i]), Path(out.npz[i]), Path(out.frame[i])),
                        snakemake.params.slicing, snakemake.params.normalisation, snakemake.params.seed,
                        (snakemake.wildcards.subject, phase))
