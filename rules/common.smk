# Shared helpers: the cohorts of the config, their subjects, and path builders. No rule here.
from ndm.anatomy import SURFACES
from ndm.cohorts import load_cohorts, selected_cohorts

R = config.get("results", "results")
# Every configured cohort resolves (a model trained on one cohort serves all); `cohorts_only` narrows the targets.
COHORTS = load_cohorts({**config, "cohorts_only": []}, R)
TARGET_COHORTS = selected_cohorts(config)
for _cohort in COHORTS.values():
    if _cohort.synthetic is None:
        validate(_cohort.table, "../workflow/schemas/sheet.schema.yaml")

wildcard_constraints:
    cohort="[A-Za-z0-9_-]+",
    subject="[A-Za-z0-9._-]+",
    phase="ED|ES",


def labels_of(cohort):
    return COHORTS[cohort].labels.as_dict()


def subject_phases(cohort):
    """(subject, phase) pairs of one cohort, in sheet order."""
    table = COHORTS[cohort].table
    return list(zip(table["subject"], table["phase"]))


def per_subject_phase(pattern, cohort):
    """Expand a path pattern with {cohort}, {subject}, {phase} over one cohort."""
    return [pattern.format(cohort=cohort, subject=s, phase=p) for s, p in subject_phases(cohort)]


def mask_of(wildcards):
    return COHORTS[wildcards.cohort].mask(wildcards.subject, wildcards.phase)


def preparation_outputs(cohort):
    """Every per-subject preparation file of one cohort, plus its summary table and QC montage."""
    files = []
    for pattern in (
        R + "/{cohort}/gt/{subject}/{phase}/lv_endo.vtp",
        R + "/{cohort}/points/{subject}/{phase}/points.csv",
        R + "/{cohort}/inputs/{subject}/{phase}/input.npz",
    ):
        files += per_subject_phase(pattern, cohort)
    files.append(f"{R}/{cohort}/tables/preparation.csv")
    if config.get("qc", {}).get("render", True):
        files.append(f"{R}/{cohort}/qc/montage.png")
    return files
