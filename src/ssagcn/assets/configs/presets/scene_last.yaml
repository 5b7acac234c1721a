# SSAGCN-w/o-seq (Table 1): the scene attention of the last observed step only, repeated over the
# observed steps; otherwise as the scene preset.
inherit: scene.yaml
model:
  scene: last
