# Baselines on the same inputs with the same output layout as the models: results/{cohort}/recon/{method}/...,
# one job per cohort and baseline (the method built once, as `reconstruct` loads a model once; ndm.methods):
#   fit:      per-subject fitting of the deformable model, no learning (ndm.baselines.fit)
#   template: the template model's training reconstructions' mean shape adapted by CPD (ndm.baselines.template)
#   mrnet:    the MR-Net baseline (ndm.baselines.mrnet), trained by mrnet_train
# The learned baselines (ndm_un: sparse supervision, nmf: the NODE flow alone) are models under `models:`.


rule template_build:
    input:
        lambda w: PLAN.recon.template_sources()["inputs"],
    output:
        template=P("template"),
    params:
        folders=lambda w: PLAN.recon.template_sources()["folders"],
    log:
        LOG("template_build", "template"),
    benchmark:
        BENCHMARK("template_build", "template")
    # The template's chain (build, baseline, evaluation) ends the default run unless it starts as soon as the
    # template model's reconstructions exist: ahead of the evaluations that are ready by then.
    priority: 5
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    script:
        "../workflow/scripts/template_build.py"


rule template_baseline:
    input:
        unpack(lambda w: PLAN.recon.clouds(w.cohort, "template")),
        template=rules.template_build.output.template,
    output:
        directory(P("recon_method", method="template")),
    params:
        spec=PLAN.recon.method_spec("template", "template_baseline"),
        out_dirs=lambda w: PLAN.recon.out_dirs(w.cohort, "template"),
        mesh_format=PLAN.config.mesh_format,
    log:
        LOG("template_baseline", "{cohort}"),
    benchmark:
        BENCHMARK("template_baseline", "{cohort}")
    priority: 5
    threads: 1
    resources:
        mem_mb=2000,
        runtime=lambda w: PLAN.recon.baseline_runtime(w.cohort, "template"),
    script:
        "../workflow/scripts/baseline.py"


rule fit_baseline:
    input:
        unpack(lambda w: PLAN.recon.clouds(w.cohort, "fit")),
    output:
        directory(P("recon_method", method="fit")),
    params:
        spec=PLAN.recon.method_spec("fit", "fit_baseline"),
        out_dirs=lambda w: PLAN.recon.out_dirs(w.cohort, "fit"),
        mesh_format=PLAN.config.mesh_format,
    log:
        LOG("fit_baseline", "{cohort}"),
    benchmark:
        BENCHMARK("fit_baseline", "{cohort}")
    threads: 1
    resources:
        mem_mb=2000,
        runtime=lambda w: PLAN.recon.baseline_runtime(w.cohort, "fit"),
    script:
        "../workflow/scripts/baseline.py"


rule mrnet_train:
    input:
        unpack(lambda w: PLAN.train.mrnet_inputs()),
    output:
        model=P("mrnet_model"),
        log=P("mrnet_log"),
    params:
        mrnet=PLAN.config.mrnet,
        seed=PLAN.config.seed,
        extent=PLAN.config.extent,
    log:
        LOG("mrnet_train", "mrnet"),
    benchmark:
        BENCHMARK("mrnet_train", "mrnet")
    # No input from the NDM models: start it during their training, not after (it is the longest single job
    # after them, and its evaluation ends the default run otherwise).
    priority: 10
    threads: 1
    resources:
        mem_mb=3000,
        runtime=60,
    script:
        "../workflow/scripts/mrnet_train.py"


rule mrnet_baseline:
    input:
        unpack(lambda w: PLAN.recon.clouds(w.cohort, "mrnet")),
        model=rules.mrnet_train.output.model,
    output:
        directory(P("recon_method", method="mrnet")),
    params:
        spec=PLAN.recon.method_spec("mrnet", "mrnet_baseline"),
        out_dirs=lambda w: PLAN.recon.out_dirs(w.cohort, "mrnet"),
        mesh_format=PLAN.config.mesh_format,
    log:
        LOG("mrnet_baseline", "{cohort}"),
    benchmark:
        BENCHMARK("mrnet_baseline", "{cohort}")
    priority: 5
    threads: 1
    resources:
        mem_mb=2000,
        runtime=lambda w: PLAN.recon.baseline_runtime(w.cohort, "mrnet"),
    script:
        "../workflow/scripts/baseline.py"
