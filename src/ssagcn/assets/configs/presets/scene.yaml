# SSAGCN with its scene branch (paper Sec. III-D, Eq. 7-10): scene attention C_i^t (8 dims) at every
# observed step, embedded with the displacement by phi (2 + 8 -> 5). The encoder was chosen on val
# (docs/experiments.md). `--preset scene_last` is SSAGCN-w/o-seq; no preset is w/o-sen.
model:
  scene: full
  scene_dim: 8
  scene_encoder: efficientnet_lite0
