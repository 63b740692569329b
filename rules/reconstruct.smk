# Inference, one job per (cohort, model): the checkpoint and torch are loaded once for all its subjects.
# Models in `reconstruct.models` (default: all) reconstruct every subject and phase (the atlas needs them);
# the others reconstruct the evaluation split (`evaluate.split`) only.
RECONSTRUCT_ALL = config.get("reconstruct", {}).get("models", list(MODELS))
RECON_FILES = [f"{s}.vtp" for s in SURFACES] + ["combined.vtp", "params.csv", "frame.json"]


def reconstruction_cases(cohort, model):
    """(subject, phase) pairs that `model` reconstructs in `cohort`."""
    c = COHORTS[cohort]
    split = config.get("evaluate", {}).get("split", "test")
    subjects = c.subjects if model in RECONSTRUCT_ALL or split == "all" else c.subjects_in(split)
    return [(s, p) for s in subjects for p in c.phases(s)]


def reconstruction_outputs(cohort):
    """Every reconstruction file of `cohort`, by every model the `atlas` target trains."""
    return [f"{R}/{cohort}/recon/{m}/{s}/{p}/{name}" for m in MAIN_MODELS
            for s, p in reconstruction_cases(cohort, m) for name in RECON_FILES]


for _cohort in COHORTS:
    for _model in MODELS:
        _cases = reconstruction_cases(_cohort, _model)
        if not _cases:
            continue

        rule:
            name:
                f"reconstruct_{_cohort}_{_model}".replace("-", "_")
            input:
                points=[f"{R}/{_cohort}/points/{s}/{p}/points.csv" for s, p in _cases],
                planes=[f"{R}/{_cohort}/points/{s}/{p}/planes.json" for s, p in _cases],
                model=f"{R}/models/{_model}/model.pt",
            output:
                [f"{R}/{_cohort}/recon/{_model}/{s}/{p}/{name}" for s, p in _cases for name in RECON_FILES],
            params:
                out_dirs=[f"{R}/{_cohort}/recon/{_model}/{s}/{p}" for s, p in _cases],
                refine_steps=model_settings(_model).refine_steps,
                seed=config["seed"],
            log:
                f"logs/reconstruct/{_cohort}/{_model}.log",
            benchmark:
                f"benchmarks/reconstruct/{_cohort}/{_model}.tsv"
            threads: 1
            resources:
                mem_mb=2000,
                runtime=5 + len(_cases) // 10,
            script:
                "../workflow/scripts/reconstruct.py"
