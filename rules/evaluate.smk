# Evaluation of every method's reconstructions on each cohort's evaluation split: per-subject metrics,
# ED->ES registration and capped-mesh volumes (one job per cohort and method), then the cohort's tables
# (CSV + Markdown, paper Tables 1-2, clinical indices vs voxel counts) and figures (paper Figs. 6-7).
# Config: `evaluate: {methods: [...], split: test, n_points: 3000, seed: 0, residual: true, figure_subjects: 2}`,
# `ablation: {models: [...]}`. Needs `MODELS` (rules/train.smk) and rules/common.smk.
EVALUATE = config.get("evaluate", {}) or {}


def evaluation_methods():
    """Methods evaluated (config `evaluate.methods`; default: every model under `models:`)."""
    return list(EVALUATE.get("methods") or list(config.get("models", {})))


def evaluation_split():
    return EVALUATE.get("split", "test")


def evaluation_subjects(cohort):
    """Subjects of the evaluation split (`all`: every subject), sorted."""
    split = evaluation_split()
    c = COHORTS[cohort]
    return c.subjects if split == "all" else c.subjects_in(split)


def _split_of(cohort):
    table = COHORTS[cohort].table
    return dict(zip(table["subject"], table["split"]))


def evaluation_cases(cohort, method=None):
    """One dict per evaluated (subject, phase): subject, phase, split, gt_dir, mask (+ recon_dir of `method`)."""
    c = COHORTS[cohort]
    split = _split_of(cohort)
    cases = []
    for subject in evaluation_subjects(cohort):
        for phase in c.phases(subject):
            case = {"subject": subject, "phase": phase, "split": split[subject], "mask": c.mask(subject, phase),
                    "gt_dir": f"{R}/{cohort}/gt/{subject}/{phase}"}
            if method is not None:
                case["recon_dir"] = f"{R}/{cohort}/recon/{method}/{subject}/{phase}"
            cases.append(case)
    return cases


def _surfaces_of(folders):
    return [f"{d}/{s}.vtp" for d in folders for s in SURFACES]


def _method_inputs(wildcards):
    cases = evaluation_cases(wildcards.cohort, wildcards.method)
    return {"gt": _surfaces_of([c["gt_dir"] for c in cases]), "recon": _surfaces_of([c["recon_dir"] for c in cases])}


def _per_method(cohort, name, methods=None):
    return [f"{R}/{cohort}/eval/{m}/{name}.csv" for m in (evaluation_methods() if methods is None else methods)]


def figure_subjects(cohort):
    """Subjects drawn in Figs. 6-7: config `evaluate.figure_subjects` (a count, default 2, or a list of names)."""
    chosen = EVALUATE.get("figure_subjects", 2)
    subjects = evaluation_subjects(cohort)
    if isinstance(chosen, int):
        return subjects[:chosen]
    return [s for s in chosen if s in subjects]


def fig6_cases(cohort):
    cases = [c for c in evaluation_cases(cohort) if c["subject"] in figure_subjects(cohort)]
    for c in cases:
        c["recon_dirs"] = {m: f"{R}/{cohort}/recon/{m}/{c['subject']}/{c['phase']}" for m in evaluation_methods()}
    return cases


def fig7_case(cohort):
    """The first figure subject (else the first evaluation subject) with both phases, or None."""
    c = COHORTS[cohort]
    for subject in figure_subjects(cohort) + evaluation_subjects(cohort):
        if {"ED", "ES"} <= set(c.phases(subject)):
            return {"subject": subject, "gt_ed": f"{R}/{cohort}/gt/{subject}/ED",
                    "gt_es": f"{R}/{cohort}/gt/{subject}/ES",
                    "recon_dirs": {m: (f"{R}/{cohort}/recon/{m}/{subject}/ED", f"{R}/{cohort}/recon/{m}/{subject}/ES")
                                   for m in evaluation_methods()}}
    return None


def _figure_inputs(wildcards):
    folders = []
    for case in fig6_cases(wildcards.cohort):
        folders += [case["gt_dir"], *case["recon_dirs"].values()]
    case = fig7_case(wildcards.cohort)
    if case is not None:
        folders += [case["gt_ed"], case["gt_es"]] + [d for pair in case["recon_dirs"].values() for d in pair]
    return sorted(set(_surfaces_of(folders)))


def evaluation_outputs(cohort):
    """Every table and figure of one cohort's evaluation (add to the `atlas` target)."""
    tables = ["metrics.csv", "reconstruction.csv", "reconstruction.md", "registration.csv", "registration.md",
              "clinical.csv", "clinical_summary.csv", "clinical.md"]
    return [f"{R}/{cohort}/tables/{t}" for t in tables] + [f"{R}/{cohort}/figures/{f}" for f in ("fig6.png", "fig7.png")]


def ablation_models():
    return list((config.get("ablation", {}) or {}).get("models", []))


def ablation_outputs(cohort):
    return [f"{R}/{cohort}/tables/ablation.csv", f"{R}/{cohort}/tables/ablation.md"]


rule evaluate_method:
    input:
        unpack(_method_inputs),
    output:
        metrics=R + "/{cohort}/eval/{method}/metrics.csv",
        registration=R + "/{cohort}/eval/{method}/registration.csv",
        volumes=R + "/{cohort}/eval/{method}/volumes.csv",
    params:
        cases=lambda w: evaluation_cases(w.cohort, w.method),
        n_points=EVALUATE.get("n_points", 3000),
        seed=EVALUATE.get("seed", 0),
        residual=EVALUATE.get("residual", True),
    wildcard_constraints:
        method="[A-Za-z0-9_-]+",
    log:
        LOGS + "/evaluate_method/{cohort}/{method}.log",
    benchmark:
        BENCHMARKS + "/evaluate_method/{cohort}/{method}.tsv"
    threads: 2
    resources:
        mem_mb=3000,
        runtime=lambda w: 10 + len(evaluation_cases(w.cohort)),
    script:
        "../workflow/scripts/evaluate_method.py"


rule evaluation_tables:
    input:
        metrics=lambda w: _per_method(w.cohort, "metrics"),
        registration=lambda w: _per_method(w.cohort, "registration"),
        volumes=lambda w: _per_method(w.cohort, "volumes"),
        masks=lambda w: sorted({c["mask"] for c in evaluation_cases(w.cohort)}),
        gt=lambda w: _surfaces_of([c["gt_dir"] for c in evaluation_cases(w.cohort)]),
    output:
        metrics=report(R + "/{cohort}/tables/metrics.csv", caption="../workflow/report/evaluate_metrics.rst",
                       category="Evaluation", subcategory="{cohort}"),
        reconstruction=report(R + "/{cohort}/tables/reconstruction.csv",
                              caption="../workflow/report/evaluate_reconstruction.rst",
                              category="Evaluation", subcategory="{cohort}"),
        reconstruction_md=report(R + "/{cohort}/tables/reconstruction.md",
                                 caption="../workflow/report/evaluate_reconstruction.rst",
                                 category="Evaluation", subcategory="{cohort}"),
        registration=report(R + "/{cohort}/tables/registration.csv",
                            caption="../workflow/report/evaluate_registration.rst",
                            category="Evaluation", subcategory="{cohort}"),
        registration_md=report(R + "/{cohort}/tables/registration.md",
                               caption="../workflow/report/evaluate_registration.rst",
                               category="Evaluation", subcategory="{cohort}"),
        clinical=report(R + "/{cohort}/tables/clinical.csv", caption="../workflow/report/evaluate_clinical.rst",
                        category="Evaluation", subcategory="{cohort}"),
        clinical_summary=report(R + "/{cohort}/tables/clinical_summary.csv",
                                caption="../workflow/report/evaluate_clinical.rst",
                                category="Evaluation", subcategory="{cohort}"),
        clinical_md=report(R + "/{cohort}/tables/clinical.md", caption="../workflow/report/evaluate_clinical.rst",
                           category="Evaluation", subcategory="{cohort}"),
    params:
        cases=lambda w: evaluation_cases(w.cohort),
        labels=lambda w: labels_of(w.cohort),
        split=evaluation_split(),
    log:
        LOGS + "/evaluation_tables/{cohort}.log",
    benchmark:
        BENCHMARKS + "/evaluation_tables/{cohort}.tsv"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=lambda w: 5 + len(evaluation_cases(w.cohort)) // 10,
    script:
        "../workflow/scripts/evaluate_tables.py"


rule evaluation_figures:
    input:
        _figure_inputs,
    output:
        fig6=report(R + "/{cohort}/figures/fig6.png", caption="../workflow/report/evaluate_fig6.rst",
                    category="Evaluation", subcategory="{cohort}"),
        fig7=report(R + "/{cohort}/figures/fig7.png", caption="../workflow/report/evaluate_fig7.rst",
                    category="Evaluation", subcategory="{cohort}"),
    params:
        fig6_cases=lambda w: fig6_cases(w.cohort),
        fig7_case=lambda w: fig7_case(w.cohort),
        methods=evaluation_methods(),
        n_points=EVALUATE.get("n_points", 3000),
        seed=EVALUATE.get("seed", 0),
        residual=EVALUATE.get("residual", True),
    log:
        LOGS + "/evaluation_figures/{cohort}.log",
    benchmark:
        BENCHMARKS + "/evaluation_figures/{cohort}.tsv"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    script:
        "../workflow/scripts/evaluate_figures.py"


rule ablation_table:
    input:
        metrics=lambda w: _per_method(w.cohort, "metrics", ablation_models()),
    output:
        table=report(R + "/{cohort}/tables/ablation.csv", caption="../workflow/report/evaluate_ablation.rst",
                     category="Evaluation", subcategory="{cohort}"),
        markdown=report(R + "/{cohort}/tables/ablation.md", caption="../workflow/report/evaluate_ablation.rst",
                        category="Evaluation", subcategory="{cohort}"),
    params:
        variants=ablation_models(),
        split=evaluation_split(),
    log:
        LOGS + "/ablation_table/{cohort}.log",
    benchmark:
        BENCHMARKS + "/ablation_table/{cohort}.tsv"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    script:
        "../workflow/scripts/evaluate_ablation.py"


rule ablation:
    input:
        [f for c in TARGET_COHORTS for f in ablation_outputs(c)],


def evaluated_cohorts():
    """Target cohorts with ground truth that `evaluate.cohorts` lists (default: all of them)."""
    return [c for c in TARGET_COHORTS if COHORTS[c].has_masks and c in EVALUATE.get("cohorts", TARGET_COHORTS)]


rule evaluate:
    input:
        [f for c in evaluated_cohorts() for f in evaluation_outputs(c)],
        [f for c in TARGET_COHORTS if not COHORTS[c].has_masks for f in fidelity_outputs(c)],
