# Synthetic HR cohorts: one job per subject (ED and ES masks + the true generating parameters).


def synthetic_settings(cohort):
    settings = COHORTS[cohort].synthetic
    if settings is None:
        raise ValueError(f"cohort {cohort} is not synthetic")
    return settings


rule synthesise_subject:
    output:
        ed=R + "/{cohort}/data/masks/{subject}_ED.nii.gz",
        es=R + "/{cohort}/data/masks/{subject}_ES.nii.gz",
        truth=R + "/{cohort}/data/truth/{subject}.json",
    params:
        settings=lambda w: synthetic_settings(w.cohort),
        labels=lambda w: labels_of(w.cohort),
        seed=config["seed"],
        out_dir=lambda w: f"{R}/{w.cohort}/data",
    log:
        LOGS + "/synthesise_subject/{cohort}/{subject}.log",
    benchmark:
        BENCHMARKS + "/synthesise_subject/{cohort}/{subject}.tsv"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    script:
        "../workflow/scripts/synthesise_subject.py"
