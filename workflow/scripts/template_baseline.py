"""Snakemake adapter: adapt the template to one sparse cloud."""
from pathlib import Path

from ndm.baselines.template import Template, template_cloud
from ndm.logs import job_log
from ndm.reconstruct import read_cloud, write_reconstruction

with job_log(snakemake.log[0]):
    cloud, long_axis = read_cloud(snakemake.input.points, snakemake.input.planes)
    result = template_cloud(cloud, Template.load(snakemake.input.template), snakemake.params.extent, long_axis,
                            source=snakemake.input.points)
    write_reconstruction(result, Path(snakemake.output.frame).parent)
