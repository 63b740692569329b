"""Snakemake adapter: one cohort's Fig. 8 (LV, png + pdf) and its RV counterpart."""
import pandas as pd

from ndm.atlas.plots import fig8, fig8_rv
from ndm.logs import job_log

with job_log(snakemake.log[0]):
    atlas = pd.read_csv(snakemake.input.atlas)
    cohort = snakemake.wildcards.cohort
    fig8(atlas, snakemake.output.png, snakemake.output.pdf,
         title=f"Cohort {cohort}: parameter functions of the LV (mean ± SD)")
    fig8_rv(atlas, snakemake.output.rv, title=f"Cohort {cohort}: parameter functions of the RV endocardium (mean ± SD)")
