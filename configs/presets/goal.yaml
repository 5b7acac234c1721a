# Settings of the goal-sampler stage (`ssagcn train-sampler --kind goal`, ssagcn.goal): the SSAGCN
# is frozen, only the small heatmap network learns; the epoch is chosen on val best-of-K FDE.
# The stage always uses AdamW with a cosine schedule over train.epochs and does not rotate batches.
# Chosen on SDD val (results/selection/sdd_goal_val.md). model.goal_refine is a test-time setting,
# given to the trained file with `ssagcn set-sampler` (3 on SDD: results/selection/sdd_goal_refine.md);
# the epoch is chosen with the default (1).
model:
  goal_grid: 24
  goal_box: 2.6
  goal_hidden: 64
  goal_temperature: 1.0
  # two heatmaps trained side by side and averaged (a deep ensemble; val FDE in sdd_goal_val.md)
  goal_members: 2
train:
  lr: 0.003
  epochs: 20
  batch_size: 256
  weight_decay: 0.0
