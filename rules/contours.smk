# Cohorts without ground truth (`type: contours`, `type: stacks`): each method is measured by data fidelity
# (input contour point -> surface of its label) and, where the sheet lists them, against the peer tool's meshes;
# its clinical indices are tabulated (stacks: beside Simpson's volumes of the SAX segmentation).
# Config: `fidelity: {methods: [...]}` (default: ndm and every refined method); the evaluation split.


rule fidelity:
    input:
        lambda w: PLAN.fidelity.inputs(w.cohort),
    output:
        table=report(P("table", name="fidelity.csv"), caption="../workflow/report/fidelity.rst",
                     category="Evaluation", subcategory="{cohort}"),
        subjects=P("table", name="fidelity_subjects.csv"),
        agreement=P("table", name="peer_agreement.csv"),
        markdown=report(P("table", name="fidelity.md"), caption="../workflow/report/fidelity.rst",
                        category="Evaluation", subcategory="{cohort}"),
    params:
        cases=lambda w: PLAN.fidelity.cases(w.cohort),
        methods=PLAN.fidelity.methods,
        n_points=PLAN.config.evaluate.n_points,
        seed=PLAN.config.evaluate.seed,
    wildcard_constraints:
        cohort=PLAN.cohorts.pattern("contours", "stacks"),
    log:
        LOG("fidelity", "{cohort}"),
    benchmark:
        BENCHMARK("fidelity", "{cohort}")
    threads: 1
    resources:
        mem_mb=2000,
        runtime=lambda w: PLAN.fidelity.runtime(w.cohort),
    script:
        "../workflow/scripts/fidelity.py"


rule cohort_clinical:
    input:
        lambda w: PLAN.fidelity.clinical_inputs(w.cohort),
    output:
        table=report(P("table", name="clinical.csv"), caption="../workflow/report/cohort_clinical.rst",
                     category="Evaluation", subcategory="{cohort}"),
    params:
        cases=lambda w: PLAN.fidelity.clinical_cases(w.cohort),
        methods=PLAN.fidelity.methods,
        labels=lambda w: PLAN.fidelity.simpson_labels(w.cohort),
    wildcard_constraints:
        cohort=PLAN.cohorts.pattern("contours", "stacks"),
    log:
        LOG("cohort_clinical", "{cohort}"),
    benchmark:
        BENCHMARK("cohort_clinical", "{cohort}")
    threads: 1
    script:
        "../workflow/scripts/cohort_clinical.py"
