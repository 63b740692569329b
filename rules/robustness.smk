# Robustness study (target `robustness`, not part of `atlas`): the evaluation split re-sliced at controlled
# levels of one acquisition factor at a time, the others at the paper protocol, plus one `clinical` level;
# every method reconstructs every level and is measured (CD, P2F, HD95). ndm.workflow.robustness plans it.


rule robustness_slice:
    input:
        lambda w: PLAN.robustness.slice_inputs(w.cohort),
    output:
        directory(P("robustness_points")),
    wildcard_constraints:
        level=PLAN.robustness.level_pattern,
    params:
        level=lambda w: PLAN.robustness.level(w.level),
        cases=lambda w: PLAN.robustness.cases(w.cohort),
        labels=lambda w: PLAN.cohorts.labels(w.cohort),
        n_points=PLAN.config.slicing["n_points"],
        seed=PLAN.config.seed,
    log:
        LOG("robustness_slice", "{cohort}/{level}"),
    benchmark:
        BENCHMARK("robustness_slice", "{cohort}/{level}")
    threads: 1
    resources:
        mem_mb=2000,
        runtime=lambda w: PLAN.robustness.slice_runtime(w.cohort),
    script:
        "../workflow/scripts/robustness_slice.py"


rule robustness_method:
    input:
        unpack(lambda w: PLAN.robustness.method_inputs(w.cohort, w.method)),
    output:
        rows=P("robustness_rows"),
        recon=directory(P("robustness_recon")),
    wildcard_constraints:
        method="[A-Za-z0-9_-]+",
    params:
        spec=lambda w: PLAN.robustness.method_spec(w.method),
        levels=PLAN.robustness.levels,
        cases=lambda w: PLAN.robustness.cases(w.cohort),
        points_dirs=lambda w: PLAN.robustness.points_dirs(w.cohort),
        n_points=PLAN.config.evaluate.n_points,
        seed=PLAN.config.evaluate.seed,
    log:
        LOG("robustness_method", "{cohort}/{method}"),
    benchmark:
        BENCHMARK("robustness_method", "{cohort}/{method}")
    threads: 1
    resources:
        mem_mb=3000,
        runtime=lambda w: PLAN.robustness.method_runtime(w.cohort, w.method),
    script:
        "../workflow/scripts/robustness_method.py"


rule robustness_table:
    input:
        rows=lambda w: PLAN.robustness.rows(w.cohort),
    output:
        table=report(P("table", name="robustness.csv"), caption="../workflow/report/robustness.rst",
                     category="Evaluation", subcategory="{cohort}"),
        figure=report(P("figure", name="robustness.png"), caption="../workflow/report/robustness.rst",
                      category="Evaluation", subcategory="{cohort}"),
    params:
        levels=PLAN.robustness.levels,
    log:
        LOG("robustness_table", "{cohort}"),
    benchmark:
        BENCHMARK("robustness_table", "{cohort}")
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    script:
        "../workflow/scripts/robustness_table.py"


rule robustness:
    input:
        PLAN.target_inputs("robustness"),
