# Preparation, per subject and phase: ground-truth meshes, sparse cloud from plane slicing, model inputs.


rule ground_truth:
    input:
        mask=mask_of,
    output:
        lv_endo=R + "/{cohort}/gt/{subject}/{phase}/lv_endo.vtp",
        lv_epi=R + "/{cohort}/gt/{subject}/{phase}/lv_epi.vtp",
        rv=R + "/{cohort}/gt/{subject}/{phase}/rv.vtp",
    params:
        labels=lambda w: labels_of(w.cohort),
    log:
        "logs/ground_truth/{cohort}/{subject}_{phase}.log",
    benchmark:
        "benchmarks/ground_truth/{cohort}/{subject}_{phase}.tsv"
    threads: 1
    resources:
        mem_mb=1500,
        runtime=5,
    script:
        "../workflow/scripts/ground_truth.py"


rule slice_planes:
    input:
        mask=mask_of,
    output:
        points=R + "/{cohort}/points/{subject}/{phase}/points.csv",
        planes=R + "/{cohort}/points/{subject}/{phase}/planes.json",
    params:
        labels=lambda w: labels_of(w.cohort),
        slicing=config["slicing"],
        seed=config["seed"],
    log:
        "logs/slice_planes/{cohort}/{subject}_{phase}.log",
    benchmark:
        "benchmarks/slice_planes/{cohort}/{subject}_{phase}.tsv"
    threads: 1
    resources:
        mem_mb=1500,
        runtime=5,
    script:
        "../workflow/scripts/slice_planes.py"


rule model_inputs:
    input:
        points=R + "/{cohort}/points/{subject}/{phase}/points.csv",
        planes=R + "/{cohort}/points/{subject}/{phase}/planes.json",
        gt=rules.ground_truth.output,
    output:
        npz=R + "/{cohort}/inputs/{subject}/{phase}/input.npz",
        frame=R + "/{cohort}/inputs/{subject}/{phase}/frame.json",
    params:
        normalisation=config.get("normalisation", {}),
        seed=config["seed"],
    log:
        "logs/model_inputs/{cohort}/{subject}_{phase}.log",
    benchmark:
        "benchmarks/model_inputs/{cohort}/{subject}_{phase}.tsv"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    script:
        "../workflow/scripts/model_inputs.py"


rule qc_render:
    input:
        gt=rules.ground_truth.output,
        points=R + "/{cohort}/points/{subject}/{phase}/points.csv",
        planes=R + "/{cohort}/points/{subject}/{phase}/planes.json",
    output:
        png=report(
            R + "/{cohort}/qc/{subject}_{phase}.png",
            caption="../workflow/report/qc_subject.rst",
            category="Preparation",
            subcategory="{cohort}",
        ),
    log:
        "logs/qc_render/{cohort}/{subject}_{phase}.log",
    benchmark:
        "benchmarks/qc_render/{cohort}/{subject}_{phase}.tsv"
    threads: 1
    resources:
        mem_mb=1500,
        runtime=5,
    script:
        "../workflow/scripts/qc_render.py"


rule qc_montage:
    input:
        lambda w: per_subject_phase(R + "/{cohort}/qc/{subject}_{phase}.png", w.cohort),
    output:
        png=report(
            R + "/{cohort}/qc/montage.png",
            caption="../workflow/report/qc_montage.rst",
            category="Preparation",
            subcategory="{cohort}",
        ),
    log:
        "logs/qc_montage/{cohort}.log",
    benchmark:
        "benchmarks/qc_montage/{cohort}.tsv"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=5,
    script:
        "../workflow/scripts/qc_montage.py"


rule preparation_table:
    input:
        points=lambda w: per_subject_phase(R + "/{cohort}/points/{subject}/{phase}/points.csv", w.cohort),
        masks=lambda w: [COHORTS[w.cohort].mask(s, p) for s, p in subject_phases(w.cohort)],
    output:
        table=report(
            R + "/{cohort}/tables/preparation.csv",
            caption="../workflow/report/preparation.rst",
            category="Preparation",
            subcategory="{cohort}",
        ),
    params:
        table=lambda w: COHORTS[w.cohort].table,
        labels=lambda w: labels_of(w.cohort),
    log:
        "logs/preparation_table/{cohort}.log",
    benchmark:
        "benchmarks/preparation_table/{cohort}.tsv"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    script:
        "../workflow/scripts/preparation_table.py"


rule prepare:
    input:
        [f for c in TARGET_COHORTS for f in preparation_outputs(c)],
