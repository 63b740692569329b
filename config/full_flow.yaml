# The shipped pretrained model's recipe since 2026-12-24 (models/README.md): the previous shipped model's weights
# (git eb7a0e0, trained by config/full.yaml without the data-reading flow) with its flow retrained to read the input
# cloud (model.flow.data_widths of config.yaml), on config/full.yaml's cohort. Merged over config/full.yaml:
#   git show eb7a0e0:models/ndm_pretrained.pt > results_full/ndm_pretrained_eb7a0e0.pt
#   snakemake --cores 2 --configfile config/full.yaml config/full_flow.yaml -- results_full/models/ndm/model.pt
# then `python scripts/ship_model.py results_full/models/ndm/model.pt`. On a GPU add `--config device=cuda`.
training:
  init_from: results_full/ndm_pretrained_eb7a0e0.pt
  # Untilted SAX stacks, as the base model was trained: retrained on the tilted clinical stacks (SD 8 degrees) the
  # flow reached a higher validation CD (1.805 against 1.792 mm; models/README.md), so this recipe keeps them off.
  augment: {protocol: {name: clinical, sax_tilt_sd_deg: 0}}
  # 360 training subjects x ED/ES = 360 steps an epoch at batch 2: 8 epochs, 2,880 Adam steps
  stages:
    - {name: flow, epochs: 8}
