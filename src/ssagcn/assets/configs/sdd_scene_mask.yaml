# SSAGCN with a scene branch over the SDD semantic mask: a small CNN over the binary walkable map
# (data.walkable_classes of the mask classes 1 pavement, 2 road, 3 structure, 4 terrain, 5 tree),
# trained with the model. Compared on val: docs/experiments.md.
inherit: sdd_scene.yaml
model:
  scene_encoder: mask_cnn
  scene_inputs: mask
data:
  walkable_classes: [1, 2]
