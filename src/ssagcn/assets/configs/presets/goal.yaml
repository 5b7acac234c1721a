# Settings of the goal-sampler stage (`ssagcn train-sampler --kind goal`, ssagcn.goal): the SSAGCN
# is frozen, only the small heatmap network learns; the epoch is chosen on val best-of-K FDE.
# The stage always uses AdamW with a cosine schedule over train.epochs and does not rotate batches.
# Chosen on SDD val (docs/experiments.md). model.goal_refine is a test-time setting, given to the
# trained file with `ssagcn set-sampler`; the epoch is chosen with the default (1). The shipped SDD
# model is made from this preset by the recipe recipes/sdd_goal.yaml.
model:
  goal_grid: 24
  goal_box: 2.6
  goal_hidden: 64
  goal_temperature: 1.0
  # one heatmap per run; runs of other seeds are merged into an ensemble afterwards (ssagcn merge-goal)
  goal_members: 1
train:
  lr: 0.003
  epochs: 20
  batch_size: 256
  weight_decay: 0.0
