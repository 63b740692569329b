"""Snakemake adapter: one subject's cycle (volume-time curves, ED/ES from the LV curve, parameters over time)."""
from ndm.cycle.analysis import analyse_cycle
from ndm.logs import job_log

with job_log(snakemake.log[0]):
    w = snakemake.wildcards
    analyse_cycle(dict(zip(snakemake.params.frames, snakemake.params.recon_dirs)), snakemake.output.volumes,
                  snakemake.output.parameters, snakemake.output.phases, snakemake.output.volumes_png,
                  snakemake.output.parameters_png, title=f"{w.cohort} {w.subject}")
