# Inference: every subject and phase of every cohort, by every model the config lists under `reconstruct`.


def reconstruction_outputs(cohort):
    """Every subject and phase reconstructed by the models of `reconstruct.models` (default: all models)."""
    files = []
    for model in config.get("reconstruct", {}).get("models", list(MODELS)):
        files += per_subject_phase(R + "/{cohort}/recon/" + model + "/{subject}/{phase}/params.csv", cohort)
    return files


rule reconstruct:
    input:
        points=R + "/{cohort}/points/{subject}/{phase}/points.csv",
        planes=R + "/{cohort}/points/{subject}/{phase}/planes.json",
        model=R + "/models/{model}/model.pt",
    output:
        meshes=expand(R + "/{{cohort}}/recon/{{model}}/{{subject}}/{{phase}}/{surface}.vtp", surface=SURFACES),
        combined=R + "/{cohort}/recon/{model}/{subject}/{phase}/combined.vtp",
        params=R + "/{cohort}/recon/{model}/{subject}/{phase}/params.csv",
        frame=R + "/{cohort}/recon/{model}/{subject}/{phase}/frame.json",
    wildcard_constraints:
        model="|".join(MODELS) or "no-model",
    params:
        refine_steps=lambda w: model_settings(w.model).refine_steps,
        seed=config["seed"],
    log:
        "logs/reconstruct/{cohort}/{model}/{subject}_{phase}.log",
    benchmark:
        "benchmarks/reconstruct/{cohort}/{model}/{subject}_{phase}.tsv"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=5,
    script:
        "../workflow/scripts/reconstruct.py"
