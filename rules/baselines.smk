# Baselines on the same inputs with the same output layout as the models: results/{cohort}/recon/{method}/...
#   fit:      per-subject fitting of the deformable model, no learning (ndm.baselines.fit)
#   template: the template model's training reconstructions' mean shape adapted by CPD (ndm.baselines.template)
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
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    script:
        "../workflow/scripts/template_build.py"


rule template_baseline:
    input:
        points=P("points"),
        planes=P("planes"),
        template=rules.template_build.output.template,
    output:
        meshes=[P("recon_file", method="template", name=f"{s}.vtp") for s in SURFACES],
        frame=P("recon_file", method="template", name="frame.json"),
    params:
        extent=PLAN.config.extent,
    log:
        LOG("template_baseline", "{cohort}/{subject}_{phase}"),
    benchmark:
        BENCHMARK("template_baseline", "{cohort}/{subject}_{phase}")
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    script:
        "../workflow/scripts/template_baseline.py"


rule fit_baseline:
    input:
        points=P("points"),
        planes=P("planes"),
    output:
        meshes=[P("recon_file", method="fit", name=f"{s}.vtp") for s in SURFACES],
        params=P("recon_file", method="fit", name="params.csv"),
        frame=P("recon_file", method="fit", name="frame.json"),
    params:
        model_config=PLAN.config.model,
        fit=PLAN.config.fit,
        extent=PLAN.config.extent,
    log:
        LOG("fit_baseline", "{cohort}/{subject}_{phase}"),
    benchmark:
        BENCHMARK("fit_baseline", "{cohort}/{subject}_{phase}")
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    script:
        "../workflow/scripts/fit_baseline.py"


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
        points=P("points"),
        planes=P("planes"),
        model=rules.mrnet_train.output.model,
    output:
        meshes=[P("recon_file", method="mrnet", name=f"{s}.vtp") for s in SURFACES],
        frame=P("recon_file", method="mrnet", name="frame.json"),
    log:
        LOG("mrnet_baseline", "{cohort}/{subject}_{phase}"),
    benchmark:
        BENCHMARK("mrnet_baseline", "{cohort}/{subject}_{phase}")
    threads: 1
    resources:
        mem_mb=2000,
        runtime=5,
    script:
        "../workflow/scripts/mrnet_baseline.py"
