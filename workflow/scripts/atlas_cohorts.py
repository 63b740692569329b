"""Snakemake adapter: every cohort's atlas (or one group's) stacked, overlaid, and compared with the reference."""
from ndm.atlas.compare import CohortAtlas, write_comparison
from ndm.logs import job_log

with job_log(snakemake.log[0]):
    cohorts = [CohortAtlas(e["name"], e["parameters"], {(s, p): f for s, p, f in e["recon_dirs"]}, e["group"],
                           e["truths"]) for e in snakemake.params.cohorts]
    write_comparison(cohorts, snakemake.params.reference, snakemake.output.atlas, snakemake.output.png,
                     snakemake.output.summary)
