# The real data (../shared/data/real) as cohorts, on top of config.yaml:
#   snakemake --cores 2 atlas --configfile config/real.yaml
#   snakemake --cores 2 cycle --configfile config/real.yaml   (whole cycles, config/bivme_cycle.tsv)
# Snakemake merges this file into config.yaml, so the synthetic cohort still trains the model; the real
# subjects (split: test) are prepared, reconstructed by the synthetic-trained model with and without test-time
# refinement, and evaluated: the HR subject against its ground truth, the contour patients (bivme, the six ToF
# patients) and the UK Biobank stacks by data fidelity and clinical indices (the stacks beside Simpson's volumes of
# their SAX segmentation); results/atlas/summary.md compares every cohort's atlas with the synthetic normal hearts.
cohorts:
  # One subject's real HR label maps (ED, ES): ground truth from the masks, sparse cloud from slicing.
  ghdheart:
    sheet: config/ghdheart.tsv
    labels: {lv_blood_pool: 1, lv_myocardium: 2, rv_blood_pool: 4}
  # One patient's real CMR contours (biv-me guide points, ED = frame 000, ES = frame 009) and biv-me's meshes.
  bivme:
    sheet: config/bivme.tsv
    type: contours
  # One UK Biobank demo subject as scanned (ED, ES): SAX segmentation stack + 4-chamber LAX slice, UK Biobank numbers.
  ukbb:
    sheet: config/ukbb.tsv
    type: stacks
    labels: ukbb
  # Six repaired tetralogy-of-Fallot patients (CAP, manual CVI42 contours, ED and ES; biventricular epicardium
  # split per slice by ndm.io.gp) and the CAP pipeline's own biv-me fits of them as the peer.
  tof:
    sheet: config/tof.tsv
    type: contours

# A second refined method that also estimates one in-plane shift per slice (breath-hold misalignment); not aligned to
# the unshifted points afterwards.
reconstruct:
  refined:
    ndm_refined_shifts: {model: ndm, steps: 200, lr: 0.05, slice_shifts: true, shift_weight: 10.0, align: none}

evaluate:
  cohorts: [synthetic, ghdheart]
  methods: [ndm, ndm_refined, ndm_un, nmf, template, fit]

fidelity:
  methods: [ndm, ndm_refined, ndm_refined_shifts]

# The ToF atlas is made of the refined reconstructions (the forward pass of a model trained on normal hearts
# underfits their dilated RVs); in the all-cohorts atlas the synthetic cohort stands as its `normal` group,
# and results/atlas/summary.md gives every cohort's differences from it.
atlas:
  models: {tof: ndm_refined}
  groups: {synthetic: normal}
  reference: synthetic

# Whole cycles: all 25 frames of bivme-patient1, every frame reconstructed by one model (target `cycle`).
cycle:
  method: ndm_refined   # the forward pass finds ES two frames late; refinement: about 5 s a frame
  sheets: {bivme: config/bivme_cycle.tsv}
