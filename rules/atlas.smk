# Population atlas of the parameter functions (Fig. 8): per cohort, then all cohorts together.
# Config: `atlas: {model: ndm, split: all}` (split: all, train, val or test).


rule atlas_aggregate:
    input:
        params=lambda w: PLAN.atlas.params_inputs(w.cohort),
    output:
        parameters=P("atlas", name="parameters.csv"),
        atlas=report(
            P("atlas", name="atlas.csv"),
            caption="../workflow/report/atlas_table.rst",
            category="Atlas",
            subcategory="{cohort}",
        ),
        contraction=report(
            P("atlas", name="contraction.csv"),
            caption="../workflow/report/atlas_contraction.rst",
            category="Atlas",
            subcategory="{cohort}",
        ),
    params:
        files=lambda w: PLAN.atlas.params(w.cohort),
    log:
        LOG("atlas_aggregate", "{cohort}"),
    benchmark:
        BENCHMARK("atlas_aggregate", "{cohort}")
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    script:
        "../workflow/scripts/atlas_aggregate.py"


rule atlas_figures:
    input:
        atlas=P("atlas", name="atlas.csv"),
        parameters=P("atlas", name="parameters.csv"),
        truth=lambda w: PLAN.atlas.truth(w.cohort),
    output:
        png=report(
            P("atlas", name="fig8.png"),
            caption="../workflow/report/atlas_fig8.rst",
            category="Atlas",
            subcategory="{cohort}",
        ),
        pdf=P("atlas", name="fig8.pdf"),
        groups=report(
            P("atlas", name="fig8_groups.png"),
            caption="../workflow/report/atlas_fig8_groups.rst",
            category="Atlas",
            subcategory="{cohort}",
        ),
        rv=report(
            P("atlas", name="fig8_rv.png"),
            caption="../workflow/report/atlas_fig8_rv.rst",
            category="Atlas",
            subcategory="{cohort}",
        ),
    log:
        LOG("atlas_figures", "{cohort}"),
    benchmark:
        BENCHMARK("atlas_figures", "{cohort}")
    threads: 1
    resources:
        mem_mb=1500,
        runtime=5,
    script:
        "../workflow/scripts/atlas_figures.py"


rule atlas_mean_shape:
    input:
        params=lambda w: PLAN.atlas.params_inputs(w.cohort),
    output:
        ed=P("atlas", name="mean_ED.vtp"),
        es=P("atlas", name="mean_ES.vtp"),
        png=report(
            P("atlas", name="mean_shape.png"),
            caption="../workflow/report/atlas_mean_shape.rst",
            category="Atlas",
            subcategory="{cohort}",
        ),
    params:
        files=lambda w: PLAN.atlas.params(w.cohort),
    log:
        LOG("atlas_mean_shape", "{cohort}"),
    benchmark:
        BENCHMARK("atlas_mean_shape", "{cohort}")
    threads: 1
    resources:
        mem_mb=2000,
        runtime=5,
    script:
        "../workflow/scripts/atlas_mean_shape.py"


rule atlas_summary:
    input:
        parameters=P("atlas", name="parameters.csv"),
        atlas=P("atlas", name="atlas.csv"),
        contraction=P("atlas", name="contraction.csv"),
        truth=lambda w: PLAN.atlas.truth(w.cohort),
        qc=P("qc_table"),
    output:
        md=report(
            P("atlas", name="summary.md"),
            caption="../workflow/report/atlas_summary.rst",
            category="Atlas",
            subcategory="{cohort}",
        ),
    params:
        model=PLAN.config.atlas.model,
        split=PLAN.config.atlas.split,
    log:
        LOG("atlas_summary", "{cohort}"),
    benchmark:
        BENCHMARK("atlas_summary", "{cohort}")
    threads: 1
    resources:
        mem_mb=1500,
        runtime=5,
    script:
        "../workflow/scripts/atlas_summary.py"


rule atlas_cohorts:
    input:
        atlases=PLAN.atlas.cohort_atlases(),
    output:
        atlas=report(
            P("atlas_all", name="atlas.csv"),
            caption="../workflow/report/atlas_cohorts_table.rst",
            category="Atlas",
            subcategory="all cohorts",
        ),
        png=report(
            P("atlas_all", name="fig8_cohorts.png"),
            caption="../workflow/report/atlas_cohorts.rst",
            category="Atlas",
            subcategory="all cohorts",
        ),
    params:
        cohorts=PLAN.cohorts.names,
    log:
        LOG("atlas_cohorts", "atlas_cohorts"),
    benchmark:
        BENCHMARK("atlas_cohorts", "atlas_cohorts")
    threads: 1
    resources:
        mem_mb=1500,
        runtime=5,
    script:
        "../workflow/scripts/atlas_cohorts.py"


# The final target: preparation, trained models, every reconstruction, atlas and evaluation of every cohort.


rule atlas:
    input:
        PLAN.target_inputs("atlas"),
