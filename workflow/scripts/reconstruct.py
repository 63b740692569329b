"""Snakemake adapter: reconstruct every listed subject and phase with one trained model."""
import torch

from ndm.logs import job_log
from ndm.reconstruct import reconstruct_many
from ndm.refine import RefineSettings

with job_log(snakemake.log[0]) as log:
    torch.set_num_threads(snakemake.threads)
    seconds = reconstruct_many(list(zip(snakemake.input.points, snakemake.input.planes, snakemake.params.out_dirs)),
                               snakemake.input.model, refine=RefineSettings.from_dict(snakemake.params.refine),
                               seed=snakemake.params.seed, mesh_format=snakemake.params.mesh_format)
    log.info("%d reconstructions, %.3f s each (median, IO included)", len(seconds), sorted(seconds)[len(seconds) // 2])
