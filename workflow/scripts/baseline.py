"""Snakemake adapter: reconstruct every listed subject and phase with one baseline (template, fit or MR-Net)."""
import torch

from ndm.logs import job_log
from ndm.methods import reconstruct_cases, runner

with job_log(snakemake.log[0]) as log:
    torch.set_num_threads(snakemake.threads)
    seconds = reconstruct_cases(runner(snakemake.params.spec),
                                zip(snakemake.input.points, snakemake.input.planes, snakemake.params.out_dirs),
                                snakemake.params.mesh_format)
    log.info("%s: %d reconstructions, %.3f s each (median, IO included)", snakemake.rule, len(seconds),
             sorted(seconds)[len(seconds) // 2])
