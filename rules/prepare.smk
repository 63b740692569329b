# Input QC per cohort (a checkpoint: the subjects it keeps decide the later jobs of a cohort), then preparation
# per subject and phase (a synthetic subject is prepared by the job that generates it, rules/synthetic.smk).
# Label maps (the mask is read once): ground-truth meshes, sparse cloud from plane slicing, normalised model
# inputs. Contour files: the sparse cloud, its planes and landmarks (ndm import-gp). Segmentation stacks: the
# sparse cloud and its planes, Simpson's volumes in their provenance (ndm import-stack). Then, per cohort, the QC
# pictures and the summary table.


checkpoint input_qc:
    input:
        lambda w: PLAN.prepare.qc_inputs(w.cohort),
    output:
        table=report(
            P("qc_table"),
            caption="../workflow/report/input_qc.rst",
            category="Preparation",
            subcategory="{cohort}",
        ),
    params:
        cohort=lambda w: PLAN.cohorts.configured[w.cohort],
        cache=lambda w: P("qc_cache", cohort=w.cohort),
        on_bad_input=PLAN.config.on_bad_input,
    log:
        LOG("input_qc", "{cohort}"),
    benchmark:
        BENCHMARK("input_qc", "{cohort}")
    priority: 100
    threads: 1
    resources:
        mem_mb=2000,
        runtime=lambda w: PLAN.prepare.qc_runtime(w.cohort),
    script:
        "../workflow/scripts/input_qc.py"


rule import_contours:
    input:
        unpack(lambda w: PLAN.prepare.contour_files(w.cohort, w.subject, w.phase)),
    output:
        points=P("points"),
        planes=P("planes"),
        landmarks=P("landmarks"),
    wildcard_constraints:
        cohort=PLAN.cohorts.pattern("contours"),
    log:
        LOG("import_contours", "{cohort}/{subject}_{phase}"),
    benchmark:
        BENCHMARK("import_contours", "{cohort}/{subject}_{phase}")
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    script:
        "../workflow/scripts/import_contours.py"


rule import_stack:
    input:
        unpack(lambda w: PLAN.prepare.stack_files(w.cohort, w.subject, w.phase)),
    output:
        points=P("points"),
        planes=P("planes"),
    params:
        labels=lambda w: PLAN.prepare.label_map(w.cohort),
    wildcard_constraints:
        cohort=PLAN.cohorts.pattern("stacks"),
    log:
        LOG("import_stack", "{cohort}/{subject}_{phase}"),
    benchmark:
        BENCHMARK("import_stack", "{cohort}/{subject}_{phase}")
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    script:
        "../workflow/scripts/import_stack.py"


rule prepare_subject:
    input:
        masks=lambda w: [PLAN.prepare.mask(w.cohort, w.subject, w.phase)],
    output:
        gt=[P("gt_surface", surface=s) for s in SURFACES],
        points=[P("points")],
        planes=[P("planes")],
        npz=[P("model_input")],
        frame=[P("input_frame")],
    wildcard_constraints:
        cohort=PLAN.cohorts.pattern("masks"),
    params:
        labels=lambda w: PLAN.cohorts.labels(w.cohort),
        slicing=PLAN.config.slicing,
        normalisation=PLAN.config.normalisation,
        seed=PLAN.config.seed,
    log:
        LOG("prepare_subject", "{cohort}/{subject}_{phase}"),
    benchmark:
        BENCHMARK("prepare_subject", "{cohort}/{subject}_{phase}")
    threads: 1
    resources:
        mem_mb=1500,
        runtime=5,
    script:
        "../workflow/scripts/prepare_subject.py"


rule qc_render:
    input:
        unpack(lambda w: PLAN.prepare.qc_render_inputs(w.cohort)),
    output:
        pngs=report(
            directory(P("qc_subjects")),
            patterns=["{name}.png"],
            caption="../workflow/report/qc_subject.rst",
            category="Preparation",
            subcategory="{cohort}",
        ),
        montage=report(
            P("qc_montage"),
            caption="../workflow/report/qc_montage.rst",
            category="Preparation",
            subcategory="{cohort}",
        ),
    params:
        titles=lambda w: PLAN.prepare.qc_titles(w.cohort),
    log:
        LOG("qc_render", "{cohort}"),
    benchmark:
        BENCHMARK("qc_render", "{cohort}")
    threads: 1
    resources:
        mem_mb=2000,
        runtime=30,
    script:
        "../workflow/scripts/qc_render.py"


rule preparation_table:
    input:
        unpack(lambda w: PLAN.prepare.table_inputs(w.cohort)),
    output:
        table=report(
            P("table", name="preparation.csv"),
            caption="../workflow/report/preparation.rst",
            category="Preparation",
            subcategory="{cohort}",
        ),
    params:
        table=lambda w: PLAN.cohorts[w.cohort].table,
        labels=lambda w: PLAN.cohorts.labels(w.cohort),
    log:
        LOG("preparation_table", "{cohort}"),
    benchmark:
        BENCHMARK("preparation_table", "{cohort}")
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    script:
        "../workflow/scripts/preparation_table.py"


rule prepare:
    input:
        PLAN.target_inputs("prepare"),
