# Stanford Drone Dataset, TrajNet split, in image pixels (GitHub issue #5). Train on datasets/sdd/train,
# select on datasets/sdd/val (5 train videos moved out, see datasets/sdd/README.md), test on datasets/sdd/test.
# Loaded by ssagcn.sdd (not ssagcn.data.load_split): `ssagcn train --dataset sdd`, `ssagcn evaluate --dataset sdd`.
inherit: base.yaml
data:
  split: sdd            # a label only: SDD has no split folder level
  root: datasets/sdd    # relative paths are taken relative to the package root
  # every TrajNet agent is one 20-step trajectory and is a target: keep windows of a single agent,
  # so all 2,829 test trajectories are evaluated
  min_peds: 1
graph:
  # pixel-scale setting: distances below 1 px are clamped in the 1/l factor of the social soft
  # attention (ETH/UCY: 0.05 m ~ 1.3 px at SDD's ~0.04 m/px). The attention itself (closing speed
  # over distance) is scale free, so no other graph setting depends on the unit.
  min_distance: 1.0
model:
  # floor on the predicted sigma in input units: 0.025 px ~ 1 mm at ~0.04 m/px, the 1 mm of ETH/UCY
  sigma_min: 0.025
