"""Snakemake adapter: train one MSL stage."""
from ndm.logs import job_log
from ndm.train.config import TrainingConfig
from ndm.train.data import load_all
from ndm.train.loop import train_stage

with job_log(snakemake.log[0]) as log:
    training = TrainingConfig.from_dict(snakemake.params.training)
    stage = next(s for s in training.stages if s.name == snakemake.wildcards.stage)
    log.info("model %s stage %s: %d train and %d val inputs, %d thread(s)", snakemake.wildcards.model,
             stage.name, len(snakemake.input.train), len(snakemake.input.val), snakemake.threads)
    train_stage(stage, training, load_all(snakemake.input.train), load_all(snakemake.input.val),
                snakemake.output.checkpoint, snakemake.output.log,
                init_checkpoint=snakemake.input.get("previous"), model_config=snakemake.params.model_config,
                seed=snakemake.params.seed, device=snakemake.params.device, threads=snakemake.threads,
                extent=snakemake.params.extent)
