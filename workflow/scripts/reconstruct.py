"""Snakemake adapter: reconstruct one subject and phase with a trained model."""
from pathlib import Path

import torch

from ndm.logs import job_log
from ndm.reconstruct import reconstruct

with job_log(snakemake.log[0]) as log:
    torch.set_num_threads(snakemake.threads)
    result = reconstruct(snakemake.input.points, snakemake.input.model, Path(snakemake.output.params).parent,
                         refine_steps=snakemake.params.refine_steps, seed=snakemake.params.seed,
                         planes_json=snakemake.input.planes)
    log.info("vertices %s", {s: m.n_points for s, m in result.meshes.items()})
