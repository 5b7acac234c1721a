# SSAGCN with its scene branch on the Stanford Drone Dataset (pixels), GitHub issue #5.
# configs/sdd.yaml (pixel settings) + what configs/presets/scene.yaml sets (`inherit:` takes one
# file, so the preset's three keys are copied here), with the attention radius in pixels.
# Train: `ssagcn train --dataset sdd --config configs/sdd_scene.yaml --out runs/sdd_scene --export checkpoints/sdd_scene.pt`
inherit: sdd.yaml
model:
  # from configs/presets/scene.yaml: scene attention C_i^t (8 dims) at every observed step
  scene: full
  scene_dim: 8
  # frozen ImageNet EfficientNet-Lite0 over the video's reference frame
  # (datasets/sdd/reference/<video>_reference.jpg), the ETH/UCY preset's encoder when sdd_scene.pt
  # was trained (chosen then on zara1 val; the preset now reads the walkable mask,
  # docs/experiments.md). It reads the RGB image only, so the walkable classes of
  # the semantic mask (ssagcn.sdd.DEFAULT_WALKABLE) do not enter this model.
  scene_encoder: efficientnet_lite0
  # the 3x3 attention points span +-scene_radius world units = pixels here (identity homography):
  # 75 px ~ 3 m at SDD's median 0.040 m/px (ETH/UCY default: 2 m)
  scene_radius: 75.0
