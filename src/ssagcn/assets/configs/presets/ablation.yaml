# Shorter schedule for ablation runs (the README says where it is used).
train:
  epochs: 40
