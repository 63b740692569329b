"""Snakemake adapter: the input QC table of one cohort (every input the sheet lists, rejected ones included)."""
from ndm.io.atomic import atomic_path
from ndm.logs import job_log
from ndm.validation import first_rejection, validate_cohort

with job_log(snakemake.log[0]) as log:
    cohort = snakemake.params.cohort
    cache = None if cohort.kind == "synthetic" else snakemake.params.cache
    verdicts = validate_cohort(cohort, cache=cache)
    for status, n in verdicts["status"].value_counts().items():
        log.info("%s: %d input(s)", status, n)
    with atomic_path(snakemake.output.table) as tmp:
        verdicts.to_csv(tmp, index=False)
    if cohort.kind == "synthetic" and first_rejection(verdicts, cohort.name):
        raise RuntimeError(f"a generated mask failed input QC (a generator bug): {first_rejection(verdicts, cohort.name)}")
