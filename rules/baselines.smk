# Baselines on the same inputs with the same output layout as the models: results/{cohort}/recon/{method}/...
#   fit:      per-subject fitting of the deformable model, no learning (ndm.baselines.fit)
#   template: the NDM training reconstructions' mean shape adapted by CPD (ndm.baselines.template)
# The learned baselines (ndm_un: sparse supervision, nmf: the NODE flow alone) are models under `models:`.
BASELINES = ("fit", "template")
TEMPLATE_MODEL = config.get("baselines", {}).get("template_model", "ndm")


def template_sources(wildcards):
    """The template model's reconstructions of the train split of its training cohorts."""
    files = []
    for cohort in MODELS[TEMPLATE_MODEL]["cohorts"]:
        c = COHORTS[cohort]
        for subject in c.subjects_in("train"):
            for phase in c.phases(subject):
                folder = f"{R}/{cohort}/recon/{TEMPLATE_MODEL}/{subject}/{phase}"
                files += [f"{folder}/{s}.vtp" for s in SURFACES] + [f"{folder}/frame.json"]
    return files


rule template_build:
    input:
        template_sources,
    output:
        template=R + "/models/template/template.npz",
    log:
        LOGS + "/template_build/template.log",
    benchmark:
        BENCHMARKS + "/template_build/template.tsv"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    script:
        "../workflow/scripts/template_build.py"


rule template_baseline:
    input:
        points=R + "/{cohort}/points/{subject}/{phase}/points.csv",
        planes=R + "/{cohort}/points/{subject}/{phase}/planes.json",
        template=rules.template_build.output.template,
    output:
        meshes=expand(R + "/{{cohort}}/recon/template/{{subject}}/{{phase}}/{surface}.vtp", surface=SURFACES),
        frame=R + "/{cohort}/recon/template/{subject}/{phase}/frame.json",
    params:
        extent=config.get("normalisation", {}).get("extent", 0.85),
    log:
        LOGS + "/template_baseline/{cohort}/{subject}_{phase}.log",
    benchmark:
        BENCHMARKS + "/template_baseline/{cohort}/{subject}_{phase}.tsv"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    script:
        "../workflow/scripts/template_baseline.py"


rule fit_baseline:
    input:
        points=R + "/{cohort}/points/{subject}/{phase}/points.csv",
        planes=R + "/{cohort}/points/{subject}/{phase}/planes.json",
    output:
        meshes=expand(R + "/{{cohort}}/recon/fit/{{subject}}/{{phase}}/{surface}.vtp", surface=SURFACES),
        params=R + "/{cohort}/recon/fit/{subject}/{phase}/params.csv",
        frame=R + "/{cohort}/recon/fit/{subject}/{phase}/frame.json",
    params:
        model_config=lambda w: config.get("model", {}),
        fit=config.get("baselines", {}).get("fit", {}),
        extent=config.get("normalisation", {}).get("extent", 0.85),
    log:
        LOGS + "/fit_baseline/{cohort}/{subject}_{phase}.log",
    benchmark:
        BENCHMARKS + "/fit_baseline/{cohort}/{subject}_{phase}.tsv"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    script:
        "../workflow/scripts/fit_baseline.py"
