# How the shipped SDD goal sampler (zoo name sdd_goal) is made from the SDD model (sdd), as
# `ssagcn reproduce --retrain --only table3` does it; every value was chosen on SDD val
# (docs/experiments.md, "SDD: scene-aware goal sampler").
# 1. one goal-sampler stage per seed: ssagcn train-sampler --kind goal (preset goal.yaml) with `set`
set:
  - data.sdd_train_stride=4   # windows every 4 steps of the train chunks stitched back into tracks
  - train.batch_size=64
  - train.epochs=10
seeds: [0, 1, 2, 3]   # four heatmaps (chosen on val over the pair 2 + 3, docs/experiments.md, "SDD: larger ensembles")
# 2. the runs' heatmaps joined into one ensemble (ssagcn merge-goal), then the test-time settings
#    given to the merged file (ssagcn set-sampler)
sampler_settings:
  - goal.refine=3
  - eval.point=goal        # K=1: the path toward the heatmap's expected goal (chosen on val, issue 21)
  - goal.point=expected
  - goal.order=across     # joint best-of-20: the goals numbered across the heading (chosen on val, issue 21)
