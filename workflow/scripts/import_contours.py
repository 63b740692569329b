"""Snakemake adapter: one guide-point file -> the sparse-cloud CSV, its planes JSON and its landmarks CSV."""
from ndm.io.gp import import_gp
from ndm.logs import job_log

with job_log(snakemake.log[0]) as log:
    points = import_gp(snakemake.input.gp, snakemake.input.slices, snakemake.output.points,
                       snakemake.output.planes, snakemake.output.landmarks)
    log.info("%d contour points: %s", len(points), points.groupby(["surface", "view"]).size().to_dict())
