# Staged (MSL) training: one job per stage, each reading the previous stage's checkpoint.
# Interrupting loses at most the stage in progress; a rerun resumes after the last finished stage.


rule train_stage:
    input:
        unpack(lambda w: PLAN.train.stage_inputs(w.model, int(w.index))),
    output:
        checkpoint=P("stage_checkpoint"),
        log=P("stage_log"),
    params:
        training=lambda w: PLAN.config.training_settings(w.model).to_dict(),
        model_config=lambda w: PLAN.config.model_config(w.model),
        seed=PLAN.config.seed,
        device=PLAN.config.device,
        extent=PLAN.config.extent,
        augment_cases=lambda w: PLAN.train.augment_cases(w.model),
    wildcard_constraints:
        index=r"\d+",
    log:
        LOG("train_stage", "{model}/{index}_{stage}"),
    benchmark:
        BENCHMARK("train_stage", "{model}/{index}_{stage}")
    threads: 1
    resources:
        mem_mb=4000,
        runtime=120,
        gpu=PLAN.train.gpus,
    script:
        "../workflow/scripts/train_stage.py"


rule train_finalise:
    input:
        checkpoints=lambda w: PLAN.train.stage_files(w.model),
        logs=lambda w: PLAN.train.stage_files(w.model, "stage_log"),
    output:
        model=P("model"),
        log=report(P("training_log"), caption="../workflow/report/training_log.rst",
                   category="Training", subcategory="{model}"),
        curve=report(P("loss_curve"), caption="../workflow/report/loss_curve.rst",
                     category="Training", subcategory="{model}"),
    wildcard_constraints:
        model=name_pattern(PLAN.config.trained_models),  # the NDM models only: models/mrnet/model.pt is MR-Net's
    log:
        LOG("train_finalise", "{model}"),
    benchmark:
        BENCHMARK("train_finalise", "{model}")
    # Seconds of work that unlock a model's reconstructions and evaluation: ahead of ready evaluations, which
    # Snakemake's greedy selector would otherwise pick first (it prefers the jobs with the largest inputs).
    priority: 5
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    script:
        "../workflow/scripts/train_finalise.py"
