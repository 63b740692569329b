from dataclasses import asdict

from ndm.refine import RefineSettings

# Inference, one job per (cohort, method): the checkpoint and torch are loaded once for all its subjects.
# Models in `reconstruct.models` (default: all) reconstruct every subject and phase (the atlas needs them);
# the others reconstruct the evaluation split (`evaluate.split`) only. Each entry NAME of `reconstruct.refined`
# is one more method: its `model`'s forward pass followed by test-time refinement (the other keys: ndm.refine.
# RefineSettings). Like every rule, these run only when a table asks for them.
RECONSTRUCT = config.get("reconstruct", {}) or {}
RECONSTRUCT_ALL = RECONSTRUCT.get("models", list(MODELS))
# method -> (model whose checkpoint it runs, refinement settings as a dict; empty: the forward pass only)
RECON_METHODS = {m: (m, {}) for m in MODELS}
for _name, _spec in (RECONSTRUCT.get("refined", {}) or {}).items():
    _spec = dict(_spec)
    _base = _spec.pop("model")
    if _base not in MODELS:
        raise ValueError(f"reconstruct.refined.{_name}.model '{_base}' is not under models: ({', '.join(MODELS)})")
    RECON_METHODS[_name] = (_base, asdict(RefineSettings.from_dict(_spec)))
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
                [f"{R}/{_cohort}/recon/{_method}/{s}/{p}/{name}" for s, p in _cases
                 for name in RECON_FILES + (["slice_shifts.csv"] if _refine.get("slice_shifts") else [])],
            params:
                out_dirs=[f"{R}/{_cohort}/recon/{_method}/{s}/{p}" for s, p in _cases],
                refine=_refine,
                seed=config["seed"],
            log:
                f"{LOGS}/reconstruct/{_cohort}/{_method}.log",
            benchmark:
                f"{BENCHMARKS}/reconstruct/{_cohort}/{_method}.tsv"
            threads: 1
            resources:
                mem_mb=2000,
                runtime=5 + (len(_cases) if _refine else len(_cases) // 10),
            script:
                "../workflow/scripts/reconstruct.py"
