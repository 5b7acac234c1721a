# Settings of the purposive-sampler stage (`ssagcn train-sampler --kind purposive`,
# ssagcn.purposive): the SSAGCN is frozen, only the small sampler network learns; the epoch is
# chosen on val best-of-K FDE. Chosen on SDD val (docs/experiments.md).
purposive:
  hidden: 128
train:
  optimizer: adamw
  scheduler: cosine
  monitor: val/min_fde
  lr: 0.003
  epochs: 100
  batch_size: 256
  weight_decay: 0.0
