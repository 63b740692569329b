# Default run: synthetic cohort, sized for CPU on a 2-core machine.
# Every key is described in docs/config.md and validated by workflow/schemas/config.schema.yaml.
seed: 0
on_bad_input: skip        # a subject whose input QC rejects leaves the run (listed in qc.csv); fail: stop at once
device: cpu
mesh_format: vtp          # reconstructions: .vtp always; vtk, obj, stl or ply adds the same meshes in that format
results: results
cohorts_only: []          # e.g. [synthetic] to rerun one cohort only

cohorts:
  # A mixture of ACDC's five groups (normal, dcm, hcm, minf, arv; 20 % each, drawn per subject; docs/generator.md):
  # 100 training, 10 validation and 10 test subjects. Each subject's group is in its truth JSON; the atlas
  # compares the groups (atlas/fig8_groups.png, summary.md).
  synthetic:
    synthetic:
      n: 120
      population: mixed
      split: {train: 0.84, val: 0.08, test: 0.08}
    labels: {lv_blood_pool: 1, lv_myocardium: 2, rv_blood_pool: 3}

slicing:
  n_sax: 10
  lax_angles_deg: {lax4ch: 0.0, lax2ch: 60.0, lax3ch: 120.0}
  n_points: 1200          # paper: 5600
  misalignment_mm: 0.0
  in_plane_spacing_mm: null   # null: the mask's in-plane voxel size

normalisation:
  extent: 0.85
  n_gt_points: 2000       # ground-truth samples per surface kept for training

qc:
  render: true

# The network (ndm.model.NDMConfig; normalised units). Keys left out keep their defaults (docs/config.md).
model:
  encoder: {n_points: 512, channels: [32, 64, 128, 256], k: 16}
  # data_widths: the velocity also reads the input cloud's points of its own surface (kernel-weighted offset to them
  # and their density at a width of 0.1, about 6 mm; docs/architecture.md, "The flow reads the cloud"). One rk4 step
  # per block keeps the forward pass within 0.3 s with it (8 velocity evaluations, each interpolating the cloud).
  flow: {hidden: 64, blocks: 2, time: 0.2, solver: rk4, steps: 1, adjoint: false, data_widths: [0.1]}

# Staged (MSL) training shared by every model; a model may override any key under models.NAME.training.
training:
  # 100 training subjects x ED/ES = 100 steps an epoch at batch 2: 11 epochs (1,100 steps) in all.
  stages:
    - {name: centre, epochs: 1}
    - {name: scale, epochs: 1}
    - {name: rotation, epochs: 1}
    - {name: a3, epochs: 1}
    - {name: offsets, epochs: 1}
    - {name: a1a2, epochs: 3}
    - {name: flow, epochs: 3}
  # Every epoch re-draws each training subject's acquisition (clinical protocol: 6-14 SAX slices, breath-hold
  # shifts, a dropped slice, 0-4 LAX views, 1.5-2.1 mm pixels, noise, a SAX stack tilted off the LV long axis;
  # docs/acquisition.md).
  augment: {protocol: {name: clinical}}
  lr: 0.001
  encoder_lr_scale: 0.01
  earlier_lr_scale: 0.2   # heads of earlier stages refine at 0.2 x lr while a stage's new component learns
  lr_schedule: cosine     # per stage, down to lr_final_scale (0.05) by its last step
  keep_best: true         # each stage keeps its epoch with the lowest validation Chamfer
  batch_size: 2
  supervision: dense
  n_targets: 600
  # roughness: the parameter functions' curvature along u (ndm.model.losses.roughness_loss). Without it the RV's
  # a1, a1_septal and axis offsets learned waves of +/-12 % (ridges between the SAX planes); 1e-6 removes them at
  # an equal test CD, 1e-5 costs 0.02 mm (docs/architecture.md, "Roughness of the parameter functions").
  weights: {chamfer: 1.0, displacement: 0.1, smoothness: 0.05, roughness: 1.0e-6}
  resolution: [20, 40]

# Trained models. ndm: the paper's NDM (dense supervision); ndm_un: sparse supervision ("Ours-un");
# nmf: the NODE flow alone from the undeformed primitive (Neural Mesh Flow with the same primitive).
models:
  ndm:
    cohorts: [synthetic]
  ndm_un:
    cohorts: [synthetic]
    training: {supervision: sparse}
  nmf:
    cohorts: [synthetic]
    # Neural Mesh Flow as published: its flow is conditioned on the shape code alone (no data_widths), and its output
    # is not aligned to the points afterwards (the NDM's forward passes are: `align`, docs/architecture.md)
    align: none
    model: {global_deformation: false, flow: {hidden: 64, blocks: 2, time: 0.2, solver: rk4, steps: 2, adjoint: false}}
    training: {stages: [{name: flow, epochs: 6}]}
  # The shipped pretrained model (models/README.md; trained by config/full.yaml): read, never trained by the run.
  ndm_pretrained:
    checkpoint: models/ndm_pretrained.pt

  # Ablations named as the paper's Table 3 (docs/metrics.md, "Ablation"): A1 without L_d and L_s, A2 without
  # L_s, A3 without L_d; `ndm` is the full model. Trained only by the `ablation` target.
  ndm_a1:
    cohorts: [synthetic]
    ablation: true
    training: {weights: {chamfer: 1.0, displacement: 0.0, smoothness: 0.0, roughness: 1.0e-6}}
  ndm_a2:
    cohorts: [synthetic]
    ablation: true
    training: {weights: {chamfer: 1.0, displacement: 0.1, smoothness: 0.0, roughness: 1.0e-6}}
  ndm_a3:
    cohorts: [synthetic]
    ablation: true
    training: {weights: {chamfer: 1.0, displacement: 0.0, smoothness: 0.05, roughness: 1.0e-6}}

reconstruct:
  models: [ndm]           # every subject (the atlas); other methods reconstruct the evaluation split only
  # Methods with test-time refinement (ndm.refine): NAME: {model, settings}; each is built only when a table asks
  # for it (config/real.yaml evaluates them). Two phases (docs/architecture.md, "Refinement as a registration"):
  # 100 Adam steps on z and the heads' outputs (flow by one midpoint step while iterating; roughness 3e-4 keeps the
  # freed parameter functions from bulging between the slices), then 60 steps of a per-subject kernel flow per surface
  # (width 0.15, about 8 mm, chosen on the validation split; 150 centres), a diffeomorphism applied after the model's
  # own flow. Both phases hold each surface's outline in every closed SAX contour's plane to that contour (`section`,
  # chosen on the validation split). Measured 2026-12-25 with the shipped model (docs/benchmarks.md, "The section
  # term"): synthetic test split 1.28 / 1.10 mm, NC 0.975 / 0.974 (template 1.46 / 1.43, 0.973 / 0.971), real
  # contours bivme-patient1 0.68 / 0.75 mm, ToF LV endo + RV 0.92 mm (1 thread; biv-me's own fits: 1.12 / 1.25, 1.24).
  # Without roughness the first phase bulges the RV (synthetic 1.84 / 1.38 mm); without the first phase the kernel
  # flow cannot travel as far as the real contours need (bivme 1.41 / 1.13 mm).
  refined:
    ndm_refined: {model: ndm, steps: 100, lr: 0.05, resolution: [20, 40], flow_steps: 1, flow_method: midpoint,
                  coverage: 0.1, anchor: 0.0, roughness: 3.0e-4, field_steps: 60, field_lr: 0.01, field_width: 0.15,
                  field_centres: 150, field_smoothness: 1.0e-3, section: 1.0, align: none}

baselines:
  template_model: ndm     # whose training reconstructions give the template's mean shape
  fit: {steps_per_stage: 25, lr: 0.05, smoothness: 0.1, resolution: [20, 40]}
  # MR-Net (Chen et al. 2021; ndm.baselines.mrnet, docs/mrnet.md): trained on template_model's cohorts. 8 epochs of
  # the 200 training subject-phases = 1,600 sample passes (30 epochs of 48 before the cohort grew: 1,440)
  mrnet: {epochs: 8}

evaluate:
  cohorts: [synthetic]    # cohorts with evaluation tables (each costs minutes: exact EMD at 3,000 points)
  methods: [ndm, ndm_pretrained, ndm_un, nmf, template, fit, mrnet]
  split: test
  n_points: 3000
  seed: 0
  figure_subjects: 2

ablation:
  models: [ndm, ndm_a1, ndm_a2, ndm_a3]   # full, A1 (neither L_d nor L_s), A2 (no L_s), A3 (no L_d)

atlas:
  model: ndm
  split: all
