# SSAGCN with its scene branch (paper Sec. III-D, Eq. 7-10): scene attention C_i^t (8 dims) at every
# observed step, embedded with the displacement by phi (2 + 8 -> 5). The encoder is the walkable
# mask itself, read at 3x3 points over +-2 m in each agent's heading frame through inv(H): chosen on
# the five splits' val files over frozen EfficientNet-Lite0 image features (docs/experiments.md,
# "a scene branch that reads the walkable mask in metres"). `--preset scene_last` is
# SSAGCN-w/o-seq; no preset is w/o-sen.
model:
  scene: full
  scene_dim: 8
  scene_encoder: walkable
