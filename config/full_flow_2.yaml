# The shipped pretrained model's recipe, step 2 of 2 (models/README.md): step 1's model (config/full_flow.yaml) trained
# 8 more flow epochs at half the rate, the epoch of lowest validation CD kept. Merged over both:
#   snakemake --cores 2 --configfile config/full.yaml config/full_flow.yaml config/full_flow_2.yaml \
#     -- results_full/models/ndm/model.pt
#   python scripts/ship_model.py results_full/models/ndm/model.pt
training:
  init_from: results_full/ndm_flow_step1.pt
  lr: 5.0e-4
