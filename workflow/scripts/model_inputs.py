"""Snakemake adapter: normalise one sparse cloud and its ground truth into model inputs."""
from pathlib import Path

from ndm.logs import job_log
from ndm.prepare.model_inputs import write_model_inputs

with job_log(snakemake.log[0]) as log:
    n = snakemake.params.normalisation
    frame = write_model_inputs(snakemake.input.points, snakemake.output.npz, snakemake.output.frame,
                               gt_dir=Path(snakemake.input.gt[0]).parent, n_gt_points=n.get("n_gt_points", 2000),
                               seed=snakemake.params.seed, extent=n.get("extent", 0.85),
                               planes_json=snakemake.input.planes)
    log.info("scale %.5f per mm, long axis from %s", frame.scale, frame.long_axis_source)
