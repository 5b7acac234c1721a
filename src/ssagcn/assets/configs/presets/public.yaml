# The authors' released code (REFERENCE.md section 1): SGD lr 0.01, StepLR(150, 0.2), 500 epochs,
# 64 graphs per step, theta 0.15 with the public normalisation, checkpoint with the lowest val loss.
graph:
  normalization: public
  theta: 0.15
train:
  optimizer: sgd
  lr: 0.01
  momentum: 0.0
  epochs: 500
  batch_size: 64
  scheduler: step
  step_size: 150
  gamma: 0.2
  monitor: val/loss
