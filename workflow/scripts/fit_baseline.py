"""Snakemake adapter: fit the deformable model to one sparse cloud (no learning)."""
from pathlib import Path

import torch

from ndm.baselines.fit import FitSettings, fit_cloud
from ndm.logs import job_log
from ndm.model import NDMConfig
from ndm.reconstruct import read_cloud, write_reconstruction

with job_log(snakemake.log[0]):
    torch.set_num_threads(snakemake.threads)
    cloud, long_axis = read_cloud(snakemake.input.points, snakemake.input.planes)
    result = fit_cloud(cloud, NDMConfig.from_dict(snakemake.params.model_config), FitSettings(**snakemake.params.fit),
                       snakemake.params.extent, long_axis, source=snakemake.input.points)
    write_reconstruction(result, Path(snakemake.output.frame).parent)
