# Input QC per cohort, then preparation per subject and phase. Label maps (one job: the mask is read once):
# ground-truth meshes, sparse cloud from plane slicing, normalised model inputs. Contour files: the sparse
# cloud, its planes and landmarks (ndm import-gp). Then, per cohort, the QC pictures and the summary table.


rule input_qc:
    input:
        lambda w: [f for s, p in subject_phases(w.cohort) for f in COHORTS[w.cohort].inputs(s, p)],
    output:
        table=report(
            R + "/{cohort}/qc.csv",
            caption="../workflow/report/input_qc.rst",
            category="Preparation",
            subcategory="{cohort}",
        ),
    params:
        cohort=lambda w: CONFIGURED[w.cohort],
        cache=lambda w: f"{R}/{w.cohort}/qc/verdicts.json",
    log:
        LOGS + "/input_qc/{cohort}.log",
    benchmark:
        BENCHMARKS + "/input_qc/{cohort}.tsv"
    priority: 100
    threads: 1
    resources:
        mem_mb=2000,
        runtime=lambda w: 5 + len(subject_phases(w.cohort)) // 20,
    script:
        "../workflow/scripts/input_qc.py"


rule import_contours:
    input:
        gp=lambda w: COHORTS[w.cohort].row(w.subject, w.phase)["gp"],
        slices=lambda w: COHORTS[w.cohort].row(w.subject, w.phase)["slices"],
    output:
        points=R + "/{cohort}/points/{subject}/{phase}/points.csv",
        planes=R + "/{cohort}/points/{subject}/{phase}/planes.json",
        landmarks=R + "/{cohort}/points/{subject}/{phase}/landmarks.csv",
    wildcard_constraints:
        cohort=cohort_pattern(cohorts_of_kind("contours")),
    log:
        LOGS + "/import_contours/{cohort}/{subject}_{phase}.log",
    benchmark:
        BENCHMARKS + "/import_contours/{cohort}/{subject}_{phase}.tsv"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    script:
        "../workflow/scripts/import_contours.py"


rule prepare_subject:
    input:
        mask=mask_of,
    output:
        gt=expand(R + "/{{cohort}}/gt/{{subject}}/{{phase}}/{surface}.vtp", surface=SURFACES),
        points=R + "/{cohort}/points/{subject}/{phase}/points.csv",
        planes=R + "/{cohort}/points/{subject}/{phase}/planes.json",
        npz=R + "/{cohort}/inputs/{subject}/{phase}/input.npz",
        frame=R + "/{cohort}/inputs/{subject}/{phase}/frame.json",
    wildcard_constraints:
        cohort=cohort_pattern(cohorts_of_kind("synthetic", "masks")),
    params:
        labels=lambda w: labels_of(w.cohort),
        slicing=config["slicing"],
        normalisation=config.get("normalisation", {}),
        seed=config["seed"],
    log:
        LOGS + "/prepare_subject/{cohort}/{subject}_{phase}.log",
    benchmark:
        BENCHMARKS + "/prepare_subject/{cohort}/{subject}_{phase}.tsv"
    threads: 1
    resources:
        mem_mb=1500,
        runtime=5,
    script:
        "../workflow/scripts/prepare_subject.py"


rule qc_render:
    input:
        gt=lambda w: per_subject_phase(R + "/{cohort}/gt/{subject}/{phase}/lv_endo.vtp", w.cohort),
        points=lambda w: per_subject_phase(R + "/{cohort}/points/{subject}/{phase}/points.csv", w.cohort),
        planes=lambda w: per_subject_phase(R + "/{cohort}/points/{subject}/{phase}/planes.json", w.cohort),
    output:
        pngs=report(
            directory(R + "/{cohort}/qc/subjects"),
            patterns=["{name}.png"],
            caption="../workflow/report/qc_subject.rst",
            category="Preparation",
            subcategory="{cohort}",
        ),
        montage=report(
            R + "/{cohort}/qc/montage.png",
            caption="../workflow/report/qc_montage.rst",
            category="Preparation",
            subcategory="{cohort}",
        ),
    params:
        titles=lambda w: [f"{s} {p}" for s, p in subject_phases(w.cohort)],
    log:
        LOGS + "/qc_render/{cohort}.log",
    benchmark:
        BENCHMARKS + "/qc_render/{cohort}.tsv"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=30,
    script:
        "../workflow/scripts/qc_render.py"


rule preparation_table:
    input:
        points=lambda w: per_subject_phase(R + "/{cohort}/points/{subject}/{phase}/points.csv", w.cohort),
        masks=lambda w: [COHORTS[w.cohort].mask(s, p) for s, p in subject_phases(w.cohort)] if COHORTS[w.cohort].has_masks else [],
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
        LOGS + "/preparation_table/{cohort}.log",
    benchmark:
        BENCHMARKS + "/preparation_table/{cohort}.tsv"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    script:
        "../workflow/scripts/preparation_table.py"


rule prepare:
    input:
        [f for c in TARGET_COHORTS for f in preparation_outputs(c)],
