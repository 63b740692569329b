# Inference, one job per (cohort, method): the checkpoint and torch are loaded once for all its subjects, and
# the job writes the folder results/{cohort}/recon/{method}/ (one subfolder per subject and phase). A method is
# a model, or an entry of `reconstruct.refined` (its model's forward pass, then test-time refinement).
# Models in `reconstruct.models` reconstruct every subject (the atlas needs them), the others the evaluation
# split only (ndm.workflow.reconstruction). Like every rule, it runs only when a table asks for it.
# `mesh_format` other than vtp writes each mesh once more in that format beside its .vtp (same stem).


rule reconstruct:
    input:
        unpack(lambda w: PLAN.recon.inputs(w.cohort, w.method)),
    output:
        directory(P("recon_method")),
    wildcard_constraints:
        method=PLAN.recon.method_pattern,
    params:
        out_dirs=lambda w: PLAN.recon.out_dirs(w.cohort, w.method),
        refine=lambda w: PLAN.recon.method(w.method).refine_params,
        seed=PLAN.config.seed,
        mesh_format=PLAN.config.mesh_format,
    log:
        LOG("reconstruct", "{cohort}/{method}"),
    benchmark:
        BENCHMARK("reconstruct", "{cohort}/{method}")
    # Ahead of ready evaluations (as train_finalise): the default run's last model waited 390 s behind them.
    priority: 5
    threads: 1
    resources:
        mem_mb=2000,
        runtime=lambda w: PLAN.recon.runtime(w.cohort, w.method),
    script:
        "../workflow/scripts/reconstruct.py"
