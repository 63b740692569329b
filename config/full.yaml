# The shipped pretrained model (models/ndm_pretrained.pt, card: models/README.md), merged over config.yaml:
#   snakemake --cores 2 --configfile config/full.yaml --set-threads train_stage=2 -- results_full/models/ndm/model.pt
# then `python scripts/ship_model.py results_full/models/ndm/model.pt` (copies it to models/ and measures the card's
# figures). On a GPU add `--config device=cuda`; the recipe is otherwise the same.
# Another seed than the default run's (0), so its subjects are others than the default cohort's, whose test split
# the card measures the model on.
seed: 1000
results: results_full

cohorts:
  synthetic:
    synthetic:
      n: 400
      population: mixed
      split: {train: 0.9, val: 0.1, test: 0.0}

training:
  # 360 training subjects x ED/ES = 360 steps an epoch at batch 2: 24 epochs (8,640 steps) in all.
  stages:
    - {name: centre, epochs: 2}
    - {name: scale, epochs: 2}
    - {name: rotation, epochs: 2}
    - {name: a3, epochs: 2}
    - {name: offsets, epochs: 2}
    - {name: a1a2, epochs: 6}
    - {name: flow, epochs: 8}
  n_targets: 1200
