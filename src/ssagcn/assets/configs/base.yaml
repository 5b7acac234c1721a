# Our default settings (chosen on val, see docs/experiments.md). Per-split files inherit this.
data:
  obs_len: 8
  pred_len: 12
  min_peds: 2
  augment_rotate: true
graph:
  kernel: ssa
  normalization: public
  theta: 0.10
model:
  target: offset
  tcn_layers: 6
  sigma_min: 0.001
train:
  optimizer: adamw
  lr: 0.01
  epochs: 150
  batch_size: 64
  scheduler: cosine
  grad_clip: 10.0
  seed: 0
  monitor: val/ade
eval:
  samples: 20
  sampler: scene_halton
