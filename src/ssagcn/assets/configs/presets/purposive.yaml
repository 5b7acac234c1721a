# Train settings of the purposive-sampler stage (`ssagcn train-sampler`, ssagcn.purposive): the
# SSAGCN is frozen, only the small sampler network learns; the epoch is chosen on val best-of-K FDE.
# The stage always uses AdamW with a cosine schedule over train.epochs.
# Chosen on SDD val (docs/experiments.md).
model:
  purposive_hidden: 128
train:
  lr: 0.003
  epochs: 100
  batch_size: 256
  weight_decay: 0.0
