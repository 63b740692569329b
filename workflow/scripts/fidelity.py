"""Snakemake adapter: data fidelity of each method on a contour cohort, and agreement with the peer's meshes."""
from ndm.evaluate.fidelity import write_fidelity
from ndm.logs import job_log

with job_log(snakemake.log[0]) as log:
    table = write_fidelity(snakemake.params.cases, snakemake.params.methods, snakemake.output.table,
                           snakemake.output.subjects, snakemake.output.agreement, snakemake.output.markdown,
                           title=f"Data fidelity ({snakemake.wildcards.cohort})", n_points=snakemake.params.n_points,
                           seed=snakemake.params.seed)
    for row in table[table["surface"] == "pooled"].itertuples():
        log.info("%s %s: pooled mean %.3f mm over %d points", row.method, row.phase, row.mean_mm, row.n_points)
