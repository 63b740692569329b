# The shipped pretrained model's recipe, step 1 of 2 (models/README.md): the weights shipped at git eb7a0e0 (trained
# by config/full.yaml without the data-reading flow) with their flow retrained to read the input cloud
# (model.flow.data_widths of config.yaml) on config/full.yaml's cohort, under the clinical augmentation with its SAX
# tilt (per-axis SD 8 degrees, as real stacks are tilted: docs/acquisition.md). Merged over config/full.yaml:
#   git show eb7a0e0:models/ndm_pretrained.pt > results_full/ndm_pretrained_eb7a0e0.pt
#   snakemake --cores 2 --configfile config/full.yaml config/full_flow.yaml -- results_full/models/ndm/model.pt
#   cp results_full/models/ndm/model.pt results_full/ndm_flow_step1.pt
# then step 2 (config/full_flow_2.yaml) and `python scripts/ship_model.py results_full/models/ndm/model.pt`.
# On a GPU add `--config device=cuda`.
training:
  init_from: results_full/ndm_pretrained_eb7a0e0.pt
  augment: {protocol: {name: clinical}}
  # 360 training subjects x ED/ES = 360 steps an epoch at batch 2: 8 epochs, 2,880 Adam steps
  stages:
    - {name: flow, epochs: 8}
