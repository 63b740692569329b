# Evaluation of every method's reconstructions on each cohort's evaluation split: per-subject metrics,
# ED->ES registration and capped-mesh volumes (one job per cohort and method), then the cohort's tables
# (CSV + Markdown, paper Tables 1-2, clinical indices vs voxel counts) and figures (paper Figs. 6-7).
# Config: `evaluate: {methods, split, n_points, seed, residual, figure_subjects, cohorts}`, `ablation: {models}`.


rule evaluate_method:
    input:
        unpack(lambda w: PLAN.evaluation.method_inputs(w.cohort, w.method)),
    output:
        metrics=P("eval_table", name="metrics"),
        registration=P("eval_table", name="registration"),
        volumes=P("eval_table", name="volumes"),
    params:
        cases=lambda w: PLAN.evaluation.cases(w.cohort, w.method),
        n_points=PLAN.config.evaluate.n_points,
        seed=PLAN.config.evaluate.seed,
        residual=PLAN.config.evaluate.residual,
    wildcard_constraints:
        method="[A-Za-z0-9_-]+",
    log:
        LOG("evaluate_method", "{cohort}/{method}"),
    benchmark:
        BENCHMARK("evaluate_method", "{cohort}/{method}")
    # One thread: on 2 cores an evaluation then runs beside a training or baseline job instead of waiting for both
    # cores (the default run's tail was one 2-thread evaluation at a time, 1.3 cores busy). A cluster profile can
    # raise it (`set-threads: {evaluate_method: 4}`): the surface comparisons spread over that many processes.
    threads: 1
    resources:
        mem_mb=3000,
        runtime=lambda w: PLAN.evaluation.method_runtime(w.cohort),
    script:
        "../workflow/scripts/evaluate_method.py"


rule evaluation_tables:
    input:
        unpack(lambda w: PLAN.evaluation.table_inputs(w.cohort)),
    output:
        metrics=evaluation_table("metrics.csv", "evaluate_metrics"),
        reconstruction=evaluation_table("reconstruction.csv", "evaluate_reconstruction"),
        reconstruction_md=evaluation_table("reconstruction.md", "evaluate_reconstruction"),
        registration=evaluation_table("registration.csv", "evaluate_registration"),
        registration_md=evaluation_table("registration.md", "evaluate_registration"),
        clinical=evaluation_table("clinical.csv", "evaluate_clinical"),
        clinical_summary=evaluation_table("clinical_summary.csv", "evaluate_clinical"),
        clinical_md=evaluation_table("clinical.md", "evaluate_clinical"),
    params:
        cases=lambda w: PLAN.evaluation.cases(w.cohort),
        labels=lambda w: PLAN.cohorts.labels(w.cohort),
        split=PLAN.config.evaluate.split,
    wildcard_constraints:
        cohort=PLAN.cohorts.pattern("synthetic", "masks"),
    log:
        LOG("evaluation_tables", "{cohort}"),
    benchmark:
        BENCHMARK("evaluation_tables", "{cohort}")
    threads: 1
    resources:
        mem_mb=2000,
        runtime=lambda w: PLAN.evaluation.table_runtime(w.cohort),
    script:
        "../workflow/scripts/evaluate_tables.py"


rule evaluation_figures:
    input:
        lambda w: PLAN.evaluation.figure_inputs(w.cohort),
    output:
        fig6=report(P("figure", name="fig6.png"), caption="../workflow/report/evaluate_fig6.rst",
                    category="Evaluation", subcategory="{cohort}"),
        fig7=report(P("figure", name="fig7.png"), caption="../workflow/report/evaluate_fig7.rst",
                    category="Evaluation", subcategory="{cohort}"),
    params:
        fig6_cases=lambda w: PLAN.evaluation.fig6_cases(w.cohort),
        fig7_case=lambda w: PLAN.evaluation.fig7_case(w.cohort),
        methods=list(PLAN.config.evaluate.methods),
        n_points=PLAN.config.evaluate.n_points,
        seed=PLAN.config.evaluate.seed,
        residual=PLAN.config.evaluate.residual,
    log:
        LOG("evaluation_figures", "{cohort}"),
    benchmark:
        BENCHMARK("evaluation_figures", "{cohort}")
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    script:
        "../workflow/scripts/evaluate_figures.py"


rule ablation_table:
    input:
        metrics=lambda w: PLAN.evaluation.per_method(w.cohort, "metrics", PLAN.config.ablation_models),
    output:
        table=evaluation_table("ablation.csv", "evaluate_ablation"),
        markdown=evaluation_table("ablation.md", "evaluate_ablation"),
    params:
        variants=list(PLAN.config.ablation_models),
        split=PLAN.config.evaluate.split,
    log:
        LOG("ablation_table", "{cohort}"),
    benchmark:
        BENCHMARK("ablation_table", "{cohort}")
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    script:
        "../workflow/scripts/evaluate_ablation.py"


rule ablation:
    input:
        PLAN.target_inputs("ablation"),


rule evaluate:
    input:
        PLAN.target_inputs("evaluate"),
