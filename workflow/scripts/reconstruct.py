"""Snakemake adapter: reconstruct every listed subject and phase with one trained model."""
import torch

from ndm.logs import job_log
from ndm.methods import model_runner, reconstruct_cases
from ndm.refine import RefineSettings

with job_log(snakemake.log[0]) as log:
    torch.set_num_threads(snakemake.threads)
    run = model_runner(snakemake.input.model, RefineSettings.from_dict(snakemake.params.refine), snakemake.params.seed)
    seconds = reconstruct_cases(run, zip(snakemake.input.points, snakemake.input.planes, snakemake.params.out_dirs),
                                snakemake.params.mesh_format)
    log.info("%d reconstructions, %.3f s each (median, IO included)", len(seconds), sorted(seconds)[len(seconds) // 2])
