# Population atlas of the parameter functions (Fig. 8): per cohort, then all cohorts together.
# Config: `atlas: {model: ndm, split: all}` (split: all, train, val or test).
ATLAS_SETTINGS = {"model": "ndm" if "ndm" in MODELS or not MODELS else next(iter(MODELS)), "split": "all",
                  **config.get("atlas", {})}
if ATLAS_SETTINGS["split"] not in ("all", "train", "val", "test"):
    raise ValueError(f"atlas.split is '{ATLAS_SETTINGS['split']}'; use all, train, val or test")
if MODELS and ATLAS_SETTINGS["model"] not in MODELS:
    raise ValueError(f"atlas.model '{ATLAS_SETTINGS['model']}' is not under models: ({', '.join(MODELS)})")
ATLAS_FILES = ("atlas.csv", "parameters.csv", "contraction.csv", "fig8.png", "fig8.pdf", "fig8_rv.png",
               "mean_ED.vtp", "mean_ES.vtp", "mean_shape.png", "summary.md")


def atlas_subjects(cohort):
    split = ATLAS_SETTINGS["split"]
    c = COHORTS[cohort]
    subjects = c.subjects if split == "all" else c.subjects_in(split)
    if not subjects:
        raise ValueError(f"atlas: cohort {cohort} has no subject in split '{split}'; set atlas.split to all, "
                         "train, val or test with subjects in it")
    return subjects


def atlas_params(wildcards):
    """Every reconstructed params.csv of the cohort's atlas subjects (each of their phases)."""
    c = COHORTS[wildcards.cohort]
    model = ATLAS_SETTINGS["model"]
    return [f"{R}/{wildcards.cohort}/recon/{model}/{s}/{p}/params.csv"
            for s in atlas_subjects(wildcards.cohort) for p in c.phases(s)]


def atlas_truth(wildcards):
    """The generator's truth JSONs of a synthetic cohort's atlas subjects (none for a sheet cohort)."""
    if COHORTS[wildcards.cohort].synthetic is None:
        return []
    return [f"{R}/{wildcards.cohort}/data/truth/{s}.json" for s in atlas_subjects(wildcards.cohort)]


def atlas_outputs(cohort):
    return [f"{R}/{cohort}/atlas/{name}" for name in ATLAS_FILES]


rule atlas_aggregate:
    input:
        params=atlas_params,
    output:
        parameters=R + "/{cohort}/atlas/parameters.csv",
        atlas=report(
            R + "/{cohort}/atlas/atlas.csv",
            caption="../workflow/report/atlas_table.rst",
            category="Atlas",
            subcategory="{cohort}",
        ),
        contraction=report(
            R + "/{cohort}/atlas/contraction.csv",
            caption="../workflow/report/atlas_contraction.rst",
            category="Atlas",
            subcategory="{cohort}",
        ),
    log:
        LOGS + "/atlas_aggregate/{cohort}.log",
    benchmark:
        BENCHMARKS + "/atlas_aggregate/{cohort}.tsv"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    script:
        "../workflow/scripts/atlas_aggregate.py"


rule atlas_figures:
    input:
        atlas=R + "/{cohort}/atlas/atlas.csv",
    output:
        png=report(
            R + "/{cohort}/atlas/fig8.png",
            caption="../workflow/report/atlas_fig8.rst",
            category="Atlas",
            subcategory="{cohort}",
        ),
        pdf=R + "/{cohort}/atlas/fig8.pdf",
        rv=report(
            R + "/{cohort}/atlas/fig8_rv.png",
            caption="../workflow/report/atlas_fig8_rv.rst",
            category="Atlas",
            subcategory="{cohort}",
        ),
    log:
        LOGS + "/atlas_figures/{cohort}.log",
    benchmark:
        BENCHMARKS + "/atlas_figures/{cohort}.tsv"
    threads: 1
    resources:
        mem_mb=1500,
        runtime=5,
    script:
        "../workflow/scripts/atlas_figures.py"


rule atlas_mean_shape:
    input:
        params=atlas_params,
    output:
        ed=R + "/{cohort}/atlas/mean_ED.vtp",
        es=R + "/{cohort}/atlas/mean_ES.vtp",
        png=report(
            R + "/{cohort}/atlas/mean_shape.png",
            caption="../workflow/report/atlas_mean_shape.rst",
            category="Atlas",
            subcategory="{cohort}",
        ),
    log:
        LOGS + "/atlas_mean_shape/{cohort}.log",
    benchmark:
        BENCHMARKS + "/atlas_mean_shape/{cohort}.tsv"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=5,
    script:
        "../workflow/scripts/atlas_mean_shape.py"


rule atlas_summary:
    input:
        parameters=R + "/{cohort}/atlas/parameters.csv",
        atlas=R + "/{cohort}/atlas/atlas.csv",
        contraction=R + "/{cohort}/atlas/contraction.csv",
        truth=atlas_truth,
        qc=R + "/{cohort}/qc.csv",
    output:
        md=report(
            R + "/{cohort}/atlas/summary.md",
            caption="../workflow/report/atlas_summary.rst",
            category="Atlas",
            subcategory="{cohort}",
        ),
    params:
        model=ATLAS_SETTINGS["model"],
        split=ATLAS_SETTINGS["split"],
    log:
        LOGS + "/atlas_summary/{cohort}.log",
    benchmark:
        BENCHMARKS + "/atlas_summary/{cohort}.tsv"
    threads: 1
    resources:
        mem_mb=1500,
        runtime=5,
    script:
        "../workflow/scripts/atlas_summary.py"


rule atlas_cohorts:
    input:
        atlases=[f"{R}/{c}/atlas/atlas.csv" for c in COHORTS],
    output:
        atlas=report(
            R + "/atlas/atlas.csv",
            caption="../workflow/report/atlas_cohorts_table.rst",
            category="Atlas",
            subcategory="all cohorts",
        ),
        png=report(
            R + "/atlas/fig8_cohorts.png",
            caption="../workflow/report/atlas_cohorts.rst",
            category="Atlas",
            subcategory="all cohorts",
        ),
    params:
        cohorts=list(COHORTS),
    log:
        LOGS + "/atlas_cohorts/atlas_cohorts.log",
    benchmark:
        BENCHMARKS + "/atlas_cohorts/atlas_cohorts.tsv"
    threads: 1
    resources:
        mem_mb=1500,
        runtime=5,
    script:
        "../workflow/scripts/atlas_cohorts.py"


# The final target: preparation, trained models and every reconstruction of every configured cohort.


rule atlas:
    input:
        rules.prepare.input,
        [f"{R}/models/{m}/model.pt" for m in MAIN_MODELS],
        [f for c in TARGET_COHORTS for f in reconstruction_outputs(c)],
        [f for c in TARGET_COHORTS for f in atlas_outputs(c)],
        rules.atlas_cohorts.output,
        rules.evaluate.input,
