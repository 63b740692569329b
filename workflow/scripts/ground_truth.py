"""Snakemake adapter: ground-truth meshes of one mask."""
from pathlib import Path

from ndm.anatomy import LabelMap
from ndm.logs import job_log
from ndm.prepare.ground_truth import write_ground_truth

with job_log(snakemake.log[0]):
    write_ground_truth(snakemake.input.mask, LabelMap.from_mapping(snakemake.params.labels),
                       Path(snakemake.output.lv_endo).parent)
