# Contour cohorts (`type: contours`): no ground truth, so each method is measured by data fidelity (input
# contour point -> surface of its label) and, where the sheet lists them, against the peer tool's meshes.
# Config: `fidelity: {methods: [...]}` (default: ndm and every refined method); the evaluated subjects are the `evaluate.split`
# (rules/evaluate.smk, included after this file: its names are used inside functions only).
_REFINED = [m for m, (_, refine) in RECON_METHODS.items() if refine]
FIDELITY_METHODS = list((config.get("fidelity", {}) or {}).get("methods", [m for m in ("ndm", *_REFINED)
                                                                            if m in RECON_METHODS]))
FIDELITY_FILES = ("fidelity.csv", "fidelity_subjects.csv", "peer_agreement.csv", "fidelity.md")


def fidelity_cases(cohort):
    """One dict per evaluated subject-phase of a contour cohort: points, recon_dirs and the peer's meshes."""
    c = COHORTS[cohort]
    cases = []
    for subject, phase in ((s, p) for s in evaluation_subjects(cohort) for p in c.phases(s)):
        case = {"subject": subject, "phase": phase, "points": f"{R}/{cohort}/points/{subject}/{phase}/points.csv",
                "planes": f"{R}/{cohort}/points/{subject}/{phase}/planes.json",
                "recon_dirs": {m: f"{R}/{cohort}/recon/{m}/{subject}/{phase}" for m in FIDELITY_METHODS}}
        if c.has_peer:
            row = c.row(subject, phase)
            case["peer"] = {s: str(row[f"peer_{s}"]) for s in SURFACES}
        cases.append(case)
    return cases


def fidelity_inputs(wildcards):
    cases = fidelity_cases(wildcards.cohort)
    files = [c["points"] for c in cases] + [c["planes"] for c in cases]
    files += [f"{d}/{s}.vtp" for c in cases for d in c["recon_dirs"].values() for s in SURFACES]
    files += [p for c in cases for p in c.get("peer", {}).values()]
    return files


def fidelity_outputs(cohort):
    return [f"{R}/{cohort}/tables/{name}" for name in FIDELITY_FILES]


rule fidelity:
    input:
        fidelity_inputs,
    output:
        table=report(R + "/{cohort}/tables/fidelity.csv", caption="../workflow/report/fidelity.rst",
                     category="Evaluation", subcategory="{cohort}"),
        subjects=R + "/{cohort}/tables/fidelity_subjects.csv",
        agreement=R + "/{cohort}/tables/peer_agreement.csv",
        markdown=report(R + "/{cohort}/tables/fidelity.md", caption="../workflow/report/fidelity.rst",
                        category="Evaluation", subcategory="{cohort}"),
    params:
        cases=lambda w: fidelity_cases(w.cohort),
        methods=FIDELITY_METHODS,
        n_points=lambda w: EVALUATE.get("n_points", 3000),
        seed=lambda w: EVALUATE.get("seed", 0),
    wildcard_constraints:
        cohort=cohort_pattern(cohorts_of_kind("contours")),
    log:
        LOGS + "/fidelity/{cohort}.log",
    benchmark:
        BENCHMARKS + "/fidelity/{cohort}.tsv"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=lambda w: 5 + len(fidelity_cases(w.cohort)),
    script:
        "../workflow/scripts/fidelity.py"
