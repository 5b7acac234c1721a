# Every ETH/UCY scene: the train and val files of all five (no scene held out), fitted on both with
# the leave-one-out schedule and its last epoch (docs/experiments.md, "A model for new scenes").
# The model to use on a recording of a new scene; it has no test number.
inherit: base.yaml
data:
  split: all
  fit_val: true
train:
  select: last
