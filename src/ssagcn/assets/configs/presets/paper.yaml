# The paper's stated settings (Sec. IV-A): SGD lr 0.001, 200 epochs, theta (R) 0.10, Eq. 6 softmax
# (read as a softmax over interacting pairs plus self, as the paper's Fig. 7 shows no edge for
# non-interacting pairs). Batch size and momentum are not stated; Social-STGCNN's (128, none) are used.
graph:
  normalization: softmax_positive
  theta: 0.10
train:
  optimizer: sgd
  lr: 0.001
  momentum: 0.0
  epochs: 200
  batch_size: 128
  scheduler: none
  monitor: val/loss
