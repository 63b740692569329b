# The real HR subject (../shared/data/real/ghdheart) as a cohort, on top of config.yaml:
#   snakemake --cores 2 atlas --configfile config/real.yaml
# Snakemake merges this file into config.yaml, so the synthetic cohort still trains the model and the real
# subject (split: test) is prepared, reconstructed and evaluated by the same stages.
cohorts:
  ghdheart:
    sheet: config/ghdheart.tsv
    labels: {lv_blood_pool: 1, lv_myocardium: 2, rv_blood_pool: 4}
