"""Snakemake adapter: the cohort's evaluation figures (Fig. 6 reconstructions, Fig. 7 registration)."""
from ndm.evaluate.figures import reconstruction_figure, registration_figure
from ndm.logs import job_log

with job_log(snakemake.log[0]):
    cohort = snakemake.wildcards.cohort
    reconstruction_figure(snakemake.params.fig6_cases, snakemake.params.methods, snakemake.output.fig6,
                          title=f"Reconstructions ({cohort})")
    registration_figure(snakemake.params.fig7_case, snakemake.params.methods, snakemake.output.fig7,
                        n_points=snakemake.params.n_points, seed=snakemake.params.seed,
                        residual=snakemake.params.residual)
