from dataclasses import asdict

from ndm.refine import RefineSettings

# Inference, one job per (cohort, method): the checkpoint and torch are loaded once for all its subjects.
# Models in `reconstruct.models` (default: all) reconstruct every subject and phase (the atlas needs them);
# the others reconstruct the evaluation split (`evaluate.split`) only. Each model in `reconstruct.refine.models`
# also gives the method `{model}_refined`: the same forward pass followed by test-time refinement
# (`reconstruct.refine`, see ndm.refine); like every rule, it runs only when a table asks for it.
RECONSTRUCT = config.get("reconstruct", {}) or {}
RECONSTRUCT_ALL = RECONSTRUCT.get("models", list(MODELS))
REFINE = dict(RECONSTRUCT.get("refine", {}) or {})
REFINED_MODELS = [m for m in REFINE.pop("models", []) if m in MODELS]
REFINE_SETTINGS = RefineSettings.from_dict(REFINE)
# method -> (model whose checkpoint it runs, refinement settings as a dict)
RECON_METHODS = {m: (m, {}) for m in MODELS}
RECON_METHODS.update({f"{m}_refined": (m, asdict(REFINE_SETTINGS)) for m in REFINED_MODELS})
RECON_FILES = [f"{s}.vtp" for s in SURFACES] + ["combined.vtp", "params.csv", "frame.json"]


def reconstruction_cases(cohort, model):
    """(subject, phase) pairs that method `model` reconstructs in `cohort`."""
    c = COHORTS[cohort]
    split = config.get("evaluate", {}).get("split", "test")
    subjects = c.subjects if model in RECONSTRUCT_ALL or split == "all" else c.subjects_in(split)
    return [(s, p) for s in subjects for p in c.phases(s)]


def reconstruction_outputs(cohort):
    """Every reconstruction file of `cohort`, by every model the `atlas` target trains."""
    return [f"{R}/{cohort}/recon/{m}/{s}/{p}/{name}" for m in MAIN_MODELS
            for s, p in reconstruction_cases(cohort, m) for name in RECON_FILES]


for _cohort in COHORTS:
    for _method, (_model, _refine) in RECON_METHODS.items():
        _cases = reconstruction_cases(_cohort, _method)
        if not _cases:
            continue

        rule:
            name:
                f"reconstruct_{_cohort}_{_method}".replace("-", "_")
            input:
                points=[f"{R}/{_cohort}/points/{s}/{p}/points.csv" for s, p in _cases],
                planes=[f"{R}/{_cohort}/points/{s}/{p}/planes.json" for s, p in _cases],
                model=f"{R}/models/{_model}/model.pt",
            output:
                [f"{R}/{_cohort}/recon/{_method}/{s}/{p}/{name}" for s, p in _cases for name in RECON_FILES],
            params:
                out_dirs=[f"{R}/{_cohort}/recon/{_method}/{s}/{p}" for s, p in _cases],
                refine=_refine,
                seed=config["seed"],
            log:
                f"logs/reconstruct/{_cohort}/{_method}.log",
            benchmark:
                f"benchmarks/reconstruct/{_cohort}/{_method}.tsv"
            threads: 1
            resources:
                mem_mb=2000,
                runtime=5 + (len(_cases) if _refine else len(_cases) // 10),
            script:
                "../workflow/scripts/reconstruct.py"
