"""Snakemake adapter: clinical indices of each method on a cohort without ground truth (stacks: with Simpson's)."""
from ndm.evaluate.clinical_cohort import write_cohort_clinical
from ndm.logs import job_log

with job_log(snakemake.log[0]) as log:
    table = write_cohort_clinical(snakemake.params.cases, snakemake.params.methods, snakemake.output.table,
                                  snakemake.params.labels)
    for row in table.to_dict("records"):
        simpson = (f" (Simpson's {row['lv_edv_ml_simpson']:.1f} mL, {row['lv_ef_pct_simpson']:.1f} %)"
                   if "lv_edv_ml_simpson" in row else "")
        log.info("%s %s: LV EDV %.1f mL, EF %.1f %%%s", row["method"], row["subject"], row["lv_edv_ml"],
                 row["lv_ef_pct"], simpson)
