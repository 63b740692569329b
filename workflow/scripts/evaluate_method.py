"""Snakemake adapter: per-subject metrics, ED->ES registration and capped volumes of one method on one cohort."""
from ndm.evaluate.subject import evaluate_method
from ndm.logs import job_log

with job_log(snakemake.log[0]):
    evaluate_method(snakemake.wildcards.method, snakemake.params.cases, snakemake.output.metrics,
                    snakemake.output.registration, snakemake.output.volumes, n_points=snakemake.params.n_points,
                    seed=snakemake.params.seed, residual=snakemake.params.residual, workers=snakemake.threads)
