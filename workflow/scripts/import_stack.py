"""Snakemake adapter: one SAX segmentation stack (+ its LAX files) -> the sparse-cloud CSV and its planes JSON."""
from ndm.io.stack import import_stack
from ndm.logs import job_log
from ndm.plausibility import check_cloud_extent

with job_log(snakemake.log[0]) as log:
    lax = {name.removeprefix("lax_"): path for name, path in snakemake.input.items() if name != "sax"}
    cloud = import_stack(snakemake.input.sax, list(lax.values()), snakemake.params.labels, snakemake.output.points,
                         snakemake.output.planes, lax_views=list(lax))
    check_cloud_extent(cloud[["x", "y", "z"]].to_numpy(float), source=snakemake.input.sax)
    log.info("%d contour points (labels %s): %s", len(cloud), snakemake.params.labels.describe(),
             cloud.groupby(["surface", "view"]).size().to_dict())
