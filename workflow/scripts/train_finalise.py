"""Snakemake adapter: publish the last stage as model.pt, with the whole training log and its loss curve."""
from ndm.logs import job_log
from ndm.train.report import finalise_model

with job_log(snakemake.log[0]):
    finalise_model(snakemake.input.checkpoints[-1], list(snakemake.input.logs), snakemake.output.model,
                   snakemake.output.log, snakemake.output.curve, model_name=snakemake.wildcards.model)
