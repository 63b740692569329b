# Snakemake 9 profile for a SLURM cluster (snakemake-executor-plugin-slurm 2.x):
#   snakemake atlas --profile profiles/slurm [--configfile config/paper.yaml]
# Set your partition / account in `default-resources` below (or on the command line, e.g.
# `--default-resources slurm_partition=gpu slurm_account=myproj`, which replaces this whole block).
# Every rule that is submitted as a job has an entry in `set-resources` (mem_mb in MB, runtime in minutes);
# these override the rules' own values. Rule names do not depend on the config (one `reconstruct` rule for every
# cohort and method). The `localrules:` of workflow/Snakefile (tables, summaries, small figures, train_finalise)
# run inside Snakemake and are never submitted, so they have no entry here.
# docs/cluster.md explains every entry; scripts/slurm-local.sh runs this profile on a one-node local cluster.
executor: slurm
jobs: 100                      # SLURM jobs in the queue at once
latency-wait: 60               # seconds to wait for outputs to appear on a shared file system
retries: 1                     # one resubmission; mem_mb/runtime below grow with `attempt`
rerun-incomplete: true
printshellcmds: true
keep-going: true

# Status from squeue: without accounting storage `sacct` fails and the status check would wait forever.
# The plugin only keeps squeue if MinJobAge >= 3 x slurm-init-seconds-before-status-checks (300 s >= 3 x 40 s
# with SLURM's defaults); otherwise it falls back to sacct whenever sacct is installed.
slurm-status-command: squeue
slurm-init-seconds-before-status-checks: 40
slurm-logdir: logs/slurm
# slurm-no-account: true       # uncomment where sbatch takes no account (-A)

default-resources:
  mem_mb: 2000
  runtime: 30
  # slurm_partition: "<PARTITION>"   # your partition (or leave out: the cluster's default partition)
  # slurm_account: "<ACCOUNT>"       # your account (or leave out: the plugin guesses it, see above)

set-resources:
  # rules/synthetic.smk, rules/prepare.smk (input_qc: the checkpoint that reads every input of a cohort)
  synthesise_subject: {mem_mb: "2000 * attempt", runtime: "10 * attempt"}   # generates and prepares one subject
  input_qc: {mem_mb: "2000 * attempt", runtime: "30 * attempt"}
  import_contours: {mem_mb: 1000, runtime: 5}
  import_stack: {mem_mb: 1000, runtime: 5}
  prepare_subject: {mem_mb: "2000 * attempt", runtime: "10 * attempt"}
  qc_render: {mem_mb: 4000, runtime: "60 * attempt"}
  # rules/train.smk: one GPU per MSL stage (sbatch --gpus=1); the paper-sized stages run up to 200 epochs
  train_stage: {mem_mb: "16000 * attempt", runtime: "720 * attempt", gpu: 1}
  # rules/reconstruct.smk: one job per (cohort, method); its runtime stays the rule's own (5 min + 1 min per 10
  # subject-phases, 1 min per subject-phase with test-time refinement), as only the rule knows the method
  reconstruct: {mem_mb: "2000 * attempt"}
  # rules/baselines.smk: template_baseline, fit_baseline and mrnet_baseline are one job per cohort; their runtimes
  # stay the rules' own (5 min + 1 per 5 subject-phases, MR-Net 1 per 10)
  template_build: {mem_mb: 4000, runtime: 30}
  template_baseline: {mem_mb: "2000 * attempt"}
  fit_baseline: {mem_mb: "2000 * attempt"}
  mrnet_train: {mem_mb: "4000 * attempt", runtime: "120 * attempt"}
  mrnet_baseline: {mem_mb: "2000 * attempt"}
  # rules/evaluate.smk: runtime grows with the cases (3 ground-truth surfaces per subject-phase); 3,000-point EMD
  evaluate_method: {mem_mb: "4000 * attempt", runtime: "(10 + 2 * len(input.gt) // 3) * attempt"}
  evaluation_figures: {mem_mb: 4000, runtime: 20}
  # rules/contours.smk
  fidelity: {mem_mb: 2000, runtime: "20 * attempt"}
  # rules/atlas.smk
  atlas_mean_shape: {mem_mb: 4000, runtime: 20}
  # rules/robustness.smk: one slicing job per level; one job per method reconstructs and measures every level
  # (its runtime stays the rule's own: 10 min + 1 per level and case for fitting or refinement, else 1 per 10)
  robustness_slice: {mem_mb: "2000 * attempt", runtime: "20 * attempt"}
  robustness_method: {mem_mb: "3000 * attempt"}
  # rules/cycle.smk: one import job per frame; one job per subject reconstructs every frame with one model (its
  # runtime stays the rule's own, as for reconstruct); the analysis reads every frame's meshes
  cycle_import: {mem_mb: 1000, runtime: 5}
  cycle_reconstruct: {mem_mb: "2000 * attempt"}
  cycle_analysis: {mem_mb: "2000 * attempt", runtime: "10 * attempt"}
