# Whole cycles of contour series (`cycle: {method: ndm, sheets: {COHORT: SHEET}}`): every frame of a cycle
# sheet is imported, reconstructed by one method (vertex k is the same (u, v) in every frame) and measured:
# results/{cohort}/cycle/{subject}/ volumes.csv|png (LV, RV), phases.json (ED, ES from the LV curve),
# parameters.csv|png (the parameter functions over time). Target `cycle`; `atlas` includes it.


rule cycle_import:
    input:
        unpack(lambda w: PLAN.cycle.import_files(w.cohort, w.subject, w.frame)),
    output:
        points=P("cycle_points"),
        planes=P("cycle_planes"),
        landmarks=P("cycle_landmarks"),
    wildcard_constraints:
        frame=r"\d+",
    log:
        LOG("cycle_import", "{cohort}/{subject}_{frame}"),
    benchmark:
        BENCHMARK("cycle_import", "{cohort}/{subject}_{frame}")
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    script:
        "../workflow/scripts/import_contours.py"


rule cycle_reconstruct:
    input:
        unpack(lambda w: PLAN.cycle.recon_inputs(w.cohort, w.subject)),
    output:
        directory(P("cycle_recon")),
    wildcard_constraints:
        method=name_pattern([PLAN.cycle.method]),
    params:
        out_dirs=lambda w: PLAN.cycle.recon_dirs(w.cohort, w.subject),
        refine=lambda w: PLAN.recon.method(w.method).refine_params,
        seed=PLAN.config.seed,
        mesh_format=PLAN.config.mesh_format,
    log:
        LOG("cycle_reconstruct", "{cohort}/{subject}_{method}"),
    benchmark:
        BENCHMARK("cycle_reconstruct", "{cohort}/{subject}_{method}")
    threads: 1
    resources:
        mem_mb=2000,
        runtime=lambda w: PLAN.cycle.runtime(w.cohort, w.subject),
    script:
        "../workflow/scripts/reconstruct.py"


rule cycle_analysis:
    input:
        recon=lambda w: PLAN.cycle.recon_folder(w.cohort, w.subject),
    output:
        volumes=P("cycle_file", name="volumes.csv"),
        volumes_png=report(P("cycle_file", name="volumes.png"), caption="../workflow/report/cycle.rst",
                           category="Cycle", subcategory="{cohort}"),
        phases=P("cycle_file", name="phases.json"),
        parameters=P("cycle_file", name="parameters.csv"),
        parameters_png=report(P("cycle_file", name="parameters.png"), caption="../workflow/report/cycle.rst",
                              category="Cycle", subcategory="{cohort}"),
    params:
        frames=lambda w: PLAN.cycle.frames(w.cohort, w.subject),
        recon_dirs=lambda w: PLAN.cycle.recon_dirs(w.cohort, w.subject),
    log:
        LOG("cycle_analysis", "{cohort}/{subject}"),
    benchmark:
        BENCHMARK("cycle_analysis", "{cohort}/{subject}")
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    script:
        "../workflow/scripts/cycle_analysis.py"


rule cycle:
    input:
        PLAN.target_inputs("cycle"),
