# Settings of the goal-sampler stage (`ssagcn train-sampler --kind goal`, ssagcn.goal): the SSAGCN
# is frozen, only the small heatmap network learns; the epoch is chosen on val best-of-K FDE.
# The stage does not rotate batches (the heatmap reads everything in the heading frame).
# Chosen on SDD val (docs/experiments.md). goal.refine is a test-time setting, given to the
# trained file with `ssagcn set-sampler`; the epoch is chosen with the default (1). The shipped SDD
# model is made from this preset by the recipe recipes/sdd_goal.yaml.
goal:
  grid: 24
  box: 2.6
  hidden: 64
  temperature: 1.0
  # one heatmap per run; runs of other seeds are merged into an ensemble afterwards (ssagcn merge-goal)
  members: 1
train:
  optimizer: adamw
  scheduler: cosine
  monitor: val/min_fde
  lr: 0.003
  epochs: 20
  batch_size: 256
  weight_decay: 0.0
