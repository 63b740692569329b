# Paper-sized run for a CUDA GPU, merged over config.yaml:
#   snakemake --cores 16 atlas --configfile config/paper.yaml --profile profiles/slurm   (or locally on a GPU box)
# Sizes from the NDM paper: 5,600 input points (10 SAX + 3 LAX planes), a point transformer with 4 blocks to
# 512 channels, 3,000 evaluation points, and the authors' 50-200 epochs per MSL stage.
device: cuda

cohorts:
  synthetic:
    synthetic:
      n: 1331                       # the size of the UK Digital Heart cohort
      population: normal
      split: {train: 0.676, val: 0.15, test: 0.174}   # 900 / 200 / 231

slicing:
  n_points: 5600

normalisation:
  n_gt_points: 5000

model:
  latent: 512
  encoder: {n_points: 5600, channels: [64, 128, 256, 512], k: 16, stride: 4}
  flow: {hidden: 128, blocks: 2, time: 0.2, solver: dopri5, steps: 4, adjoint: false, data_widths: [0.1]}

training:
  stages:
    - {name: centre, epochs: 50}
    - {name: scale, epochs: 50}
    - {name: rotation, epochs: 50}
    - {name: a3, epochs: 100}
    - {name: offsets, epochs: 100}
    - {name: a1a2, epochs: 200}
    - {name: flow, epochs: 200}
  lr: 0.0005
  batch_size: 2
  n_targets: 3000
  resolution: null

evaluate:
  n_points: 3000
