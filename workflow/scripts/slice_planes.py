"""Snakemake adapter: slice one mask at the SAX/LAX planes into a sparse labelled cloud."""
from ndm.anatomy import LabelMap
from ndm.logs import job_log
from ndm.prepare.slicing import slice_subject

with job_log(snakemake.log[0]):
    s = snakemake.params.slicing
    slice_subject(snakemake.input.mask, LabelMap.from_mapping(snakemake.params.labels),
                  snakemake.output.points, snakemake.output.planes, n_points=s["n_points"],
                  seed=snakemake.params.seed, misalignment_mm=s.get("misalignment_mm", 0.0),
                  n_sax=s["n_sax"], lax_angles_deg=s["lax_angles_deg"],
                  in_plane_spacing_mm=s.get("in_plane_spacing_mm"))
