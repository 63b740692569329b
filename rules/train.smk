# Staged (MSL) training: one job per stage, each reading the previous stage's checkpoint.
# Interrupting loses at most the stage in progress; a rerun resumes after the last finished stage.
from ndm.train.config import TrainingConfig

MODELS = config.get("models", {})
# Models that the `atlas` target trains; ablation variants (`ablation: true`) are left to the `ablation` target.
MAIN_MODELS = [m for m, spec in MODELS.items() if not spec.get("ablation", False)]


def model_settings(model):
    """The model's training settings: the global `training:` block updated by the model's own overrides."""
    merged = dict(config.get("training", {}))
    merged.update(MODELS[model].get("training", {}))
    return TrainingConfig.from_dict(merged)


def model_config(model):
    merged = dict(config.get("model", {}))
    merged.update(MODELS[model].get("model", {}))
    return merged


def stage_names(model):
    return [s.name for s in model_settings(model).stages]


def stage_checkpoint(model, index):
    name = stage_names(model)[index]
    return f"{R}/models/{model}/stages/{index}_{name}.pt"


def training_inputs(model, split):
    """Model-input files of every subject of the model's training cohorts in `split` and its phases."""
    phases = model_settings(model).phases
    files = []
    for cohort in MODELS[model]["cohorts"]:
        for subject in COHORTS[cohort].subjects_in(split):
            files += [f"{R}/{cohort}/inputs/{subject}/{p}/input.npz" for p in COHORTS[cohort].phases(subject)
                      if p in phases]
    return files


def stage_inputs(wildcards):
    index = int(wildcards.index)
    inputs = {"train": training_inputs(wildcards.model, "train"), "val": training_inputs(wildcards.model, "val")}
    if index > 0:
        inputs["previous"] = stage_checkpoint(wildcards.model, index - 1)
    return inputs


rule train_stage:
    input:
        unpack(stage_inputs),
    output:
        checkpoint=R + "/models/{model}/stages/{index}_{stage}.pt",
        log=R + "/models/{model}/stages/{index}_{stage}.csv",
    params:
        training=lambda w: model_settings(w.model).to_dict(),
        model_config=lambda w: model_config(w.model),
        seed=config["seed"],
        device=config.get("device", "cpu"),
        extent=config.get("normalisation", {}).get("extent", 0.85),
    wildcard_constraints:
        index=r"\d+",
    log:
        LOGS + "/train_stage/{model}/{index}_{stage}.log",
    benchmark:
        BENCHMARKS + "/train_stage/{model}/{index}_{stage}.tsv"
    threads: 1
    resources:
        mem_mb=4000,
        runtime=120,
        gpu=1 if config.get("device", "cpu") == "cuda" else 0,
    script:
        "../workflow/scripts/train_stage.py"


rule train_finalise:
    input:
        checkpoints=lambda w: [stage_checkpoint(w.model, i) for i in range(len(stage_names(w.model)))],
        logs=lambda w: [stage_checkpoint(w.model, i).replace(".pt", ".csv")
                        for i in range(len(stage_names(w.model)))],
    output:
        model=R + "/models/{model}/model.pt",
        log=report(R + "/models/{model}/training_log.csv", caption="../workflow/report/training_log.rst",
                   category="Training", subcategory="{model}"),
        curve=report(R + "/models/{model}/loss_curve.png", caption="../workflow/report/loss_curve.rst",
                     category="Training", subcategory="{model}"),
    log:
        LOGS + "/train_finalise/{model}.log",
    benchmark:
        BENCHMARKS + "/train_finalise/{model}.tsv"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    script:
        "../workflow/scripts/train_finalise.py"
