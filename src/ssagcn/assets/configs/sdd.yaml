# Stanford Drone Dataset, TrajNet split, in image pixels (GitHub issue #5). Train on datasets/sdd/train,
# select on datasets/sdd/val (5 train videos moved out, see datasets/sdd/README.md), test on datasets/sdd/test.
# Loaded by ssagcn.sdd (not ssagcn.data.load_split): `ssagcn train --dataset sdd`, `ssagcn evaluate --dataset sdd`.
inherit: base.yaml
data:
  dataset: sdd
  units: px             # image pixels; the model steps 0.4 s like ETH/UCY (2.5 fps)
  split: sdd            # a label only: SDD has no split folder level
  root: datasets/sdd    # relative paths are taken relative to the package assets folder
  # every TrajNet agent is one 20-step trajectory and is a target: keep windows of a single agent,
  # so all 2,829 test trajectories are evaluated
  min_peds: 1
graph:
  # pixel-scale setting: distances below 1 px are clamped in the 1/l factor of the social soft
  # attention (ETH/UCY: 0.05 m ~ 1.3 px at SDD's ~0.04 m/px). The attention itself (closing speed
  # over distance) is scale free, so no other graph setting depends on the unit.
  min_distance: 1.0
model:
  # the network works in units of 25 px (about 1 m at SDD's median 0.040 m/px): positions are divided
  # by 25 on the way in, mu and sigma multiplied by 25 on the way out, inside the model (so the
  # checkpoint takes and returns pixels). In raw pixels (input_scale 1) training does not get off the
  # ground (val ADE 64 px after 20 epochs, worse than constant velocity's 30); 10 and 50 were worse
  # than 25 on val (docs/experiments.md).
  input_scale: 25.0
  # per-step displacements, not offsets from the last observation: with offsets, a few val tracks with
  # annotation jumps of 170-880 px between observed steps get sigma of 1e5-1e7 px and wreck best-of-20 on val
  target: displacement
  # floor on the predicted sigma, in data units (pixels): 0.025 px ~ 1 mm at ~0.04 m/px, the 1 mm of
  # ETH/UCY (0.5 px gave the same val numbers)
  sigma_min: 0.025
  # a scene model on SDD must give scene_radius in pixels (e.g. 75 px ~ 3 m)
train:
  # 0.003 edged out base's 0.01 on val (K=20 per-agent 13.53 / 22.63 vs 13.65 / 22.87 px; within
  # run-to-run noise); 0.03 diverged
  lr: 0.003
