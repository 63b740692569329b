# Synthetic HR cohorts: one job per subject generates its ED and ES masks and true generating parameters, then
# prepares both phases from the masks it wrote (as prepare_subject does for a mask sheet: ground truth, sparse
# cloud, model inputs), so the interpreter and its imports are paid once per subject. Input QC (rules/prepare.smk)
# still checks every generated mask; the subjects it rejects leave the later jobs.


rule synthesise_subject:
    output:
        ed=P("synthetic_mask", phase="ED"),
        es=P("synthetic_mask", phase="ES"),
        truth=P("synthetic_truth"),
        gt=[P("gt_surface", surface=s, phase=phase) for phase in PHASES for s in SURFACES],
        points=[P("points", phase=phase) for phase in PHASES],
        planes=[P("planes", phase=phase) for phase in PHASES],
        npz=[P("model_input", phase=phase) for phase in PHASES],
        frame=[P("input_frame", phase=phase) for phase in PHASES],
    wildcard_constraints:
        cohort=PLAN.cohorts.pattern("synthetic"),
    params:
        settings=lambda w: PLAN.prepare.synthetic_settings(w.cohort),
        labels=lambda w: PLAN.cohorts.labels(w.cohort),
        seed=PLAN.config.seed,
        out_dir=lambda w: P("synthetic_data", cohort=w.cohort),
        slicing=PLAN.config.slicing,
        normalisation=PLAN.config.normalisation,
    log:
        LOG("synthesise_subject", "{cohort}/{subject}"),
    benchmark:
        BENCHMARK("synthesise_subject", "{cohort}/{subject}")
    threads: 1
    resources:
        mem_mb=1500,
        runtime=10,
    script:
        "../workflow/scripts/synthesise_subject.py"
