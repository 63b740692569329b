# Shared helpers: the cohorts of the config, their subjects, and path builders. No rule here.
import sys

from ndm.anatomy import SURFACES
from ndm.cohorts import load_cohorts, selected_cohorts
from ndm.validation import first_rejection, rejected_subjects, validate_cohort

R = config.get("results", "results")
# Job logs and Snakemake benchmark files: logs/ and benchmarks/ for the default results folder; a run with
# another `results:` keeps its own under it, so a variant never overwrites the default run's logs.
LOGS, BENCHMARKS = ("logs", "benchmarks") if R == "results" else (f"{R}/logs", f"{R}/benchmarks")
ON_BAD_INPUT = config.get("on_bad_input", "skip")
# Every configured cohort resolves (a model trained on one cohort serves all); `cohorts_only` narrows the targets.
COHORTS = load_cohorts({**config, "cohorts_only": []}, R)
TARGET_COHORTS = selected_cohorts(config)
SHEET_SCHEMAS = {"masks": "../workflow/schemas/sheet.schema.yaml",
                 "contours": "../workflow/schemas/contour_sheet.schema.yaml"}
# Input QC of sheet cohorts while planning (verdicts cached per file in {R}/{cohort}/qc/verdicts.json):
# rejected subjects leave the DAG (`on_bad_input: skip`) or stop the run with the reason (`fail`). The
# `input_qc` rule writes the same verdicts to {R}/{cohort}/qc.csv. Synthetic masks are checked by that rule.
CONFIGURED = dict(COHORTS)  # before QC: what the sheets list
for _name, _cohort in CONFIGURED.items():
    if _cohort.kind == "synthetic":
        continue
    validate(_cohort.table, SHEET_SCHEMAS[_cohort.kind])
    _verdicts = validate_cohort(_cohort, cache=f"{R}/{_name}/qc/verdicts.json")
    if ON_BAD_INPUT == "fail" and first_rejection(_verdicts, _name):
        sys.exit(f"input QC rejected {first_rejection(_verdicts, _name)}")
    COHORTS[_name] = _cohort.without(rejected_subjects(_verdicts))

wildcard_constraints:
    cohort="[A-Za-z0-9_-]+",
    subject="[A-Za-z0-9._-]+",
    phase="ED|ES",


def labels_of(cohort):
    labels = COHORTS[cohort].labels
    return labels.as_dict() if labels is not None else None


def subject_phases(cohort):
    """(subject, phase) pairs of one cohort, in sheet order."""
    table = COHORTS[cohort].table
    return list(zip(table["subject"], table["phase"]))


def per_subject_phase(pattern, cohort):
    """Expand a path pattern with {cohort}, {subject}, {phase} over one cohort."""
    return [pattern.format(cohort=cohort, subject=s, phase=p) for s, p in subject_phases(cohort)]


def mask_of(wildcards):
    return COHORTS[wildcards.cohort].mask(wildcards.subject, wildcards.phase)


def cohorts_of_kind(*kinds):
    """Names of the cohorts whose inputs are of one of ``kinds`` (synthetic, masks, contours)."""
    return [name for name, c in COHORTS.items() if c.kind in kinds]


def cohort_pattern(names):
    """A wildcard constraint matching exactly the cohort ``names`` (one that matches nothing when empty)."""
    return "|".join(names) if names else "(?!x)x"


def preparation_outputs(cohort):
    """Every per-subject preparation file of one cohort, plus its QC table, summary table and QC montage."""
    if COHORTS[cohort].has_masks:
        patterns = (R + "/{cohort}/gt/{subject}/{phase}/lv_endo.vtp", R + "/{cohort}/points/{subject}/{phase}/points.csv",
                    R + "/{cohort}/inputs/{subject}/{phase}/input.npz")
    else:
        patterns = (R + "/{cohort}/points/{subject}/{phase}/points.csv",)
    files = [f for pattern in patterns for f in per_subject_phase(pattern, cohort)]
    files += [f"{R}/{cohort}/qc.csv", f"{R}/{cohort}/tables/preparation.csv"]
    if config.get("qc", {}).get("render", True) and COHORTS[cohort].has_masks:
        files.append(f"{R}/{cohort}/qc/montage.png")
    return files
