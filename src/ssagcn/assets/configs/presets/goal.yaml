# Settings of the goal-sampler stage (`ssagcn train-sampler --kind goal`, ssagcn.goal): the SSAGCN
# is frozen, only the small heatmap network learns; the epoch is chosen on val best-of-K FDE.
# The stage always uses AdamW with a cosine schedule over train.epochs and does not rotate batches.
# Chosen on SDD val (results/selection/sdd_goal_val.md). model.goal_refine is a test-time setting,
# given to the trained file with `ssagcn set-sampler` (3 on SDD: results/selection/sdd_goal_refine.md);
# the epoch is chosen with the default (1). The shipped SDD model (checkpoints/sdd_goal.pt) merges two
# runs of this preset, seeds 2 and 3 (`ssagcn merge-goal`), each with the SDD settings
# ssagcn.sdd.SDD_GOAL_TRAIN_SETTINGS: data.sdd_train_stride=4 train.batch_size=64 train.epochs=10
# (stitched training tracks; results/selection/README.md, seventh round).
model:
  goal_grid: 24
  goal_box: 2.6
  goal_hidden: 64
  goal_temperature: 1.0
  # one heatmap per run; runs of other seeds are merged into an ensemble afterwards (ssagcn merge-goal).
  # On the release's chunks at refinement 3 the seed 0 + 1 merge had a val FDE of 17.13 (17.30 for the best run
  # with two heatmaps side by side); seeds 2 + 3 merged give 17.87, so runs spread widely.
  goal_members: 1
train:
  lr: 0.003
  epochs: 20
  batch_size: 256
  weight_decay: 0.0
