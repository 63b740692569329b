"""Snakemake adapter: the cohort's evaluation tables (metrics, reconstruction, registration, clinical)."""
from ndm.anatomy import LabelMap
from ndm.evaluate.tables import write_evaluation_tables
from ndm.logs import job_log

with job_log(snakemake.log[0]):
    out = {k: snakemake.output[k] for k in ("metrics", "reconstruction", "reconstruction_md", "registration",
                                            "registration_md", "clinical", "clinical_summary", "clinical_md")}
    write_evaluation_tables(snakemake.wildcards.cohort, snakemake.params.split, list(snakemake.input.metrics),
                            list(snakemake.input.registration), list(snakemake.input.volumes),
                            snakemake.params.cases, LabelMap.from_mapping(snakemake.params.labels), out)
