# Robustness variant: breath-hold misalignment on the synthetic cohort, on top of config.yaml:
#   snakemake --cores 2 evaluate --configfile config/misaligned.yaml
# Every slicing plane's points are shifted in-plane by 2 mm in a seeded random direction (training, validation
# and test clouds alike; the ground truth stays where it is), as consecutive breath-holds misplace 2D CMR
# slices. Models, baselines and tables go to results/misaligned/ and leave the default run untouched.
results: results/misaligned
cohorts_only: [synthetic]
slicing:
  misalignment_mm: 2.0
