# The model zoo: every model `ssagcn models` lists and `--pretrained NAME` / `load_model(NAME)` load.
# file: under ssagcn/assets/checkpoints; sha256: of that file (tests/test_zoo.py checks both).
# test: headline numbers of the file on its held-out test split, copied from `source` (the results
# file, with the command that made it); the same test checks them against that file.
# Units, time step, sampler and the val score the model was selected on are read from the file itself.
# val: for a file whose test-time settings were changed afterwards (set-sampler, merge-goal) the val
# score of the file as shipped, from the selection run that chose it (docs/experiments.md); its own
# meta keeps the stage's training-loop score (e.g. a goal stage's at refinement 1), a different number.
eth_ucy:
  file: eth_ucy.pt
  sha256: 2edcab72cc3f2fd639395eacbb1e11d216e1a9663680b8d888e560d973d317fb
  dataset: eth_ucy
  trained_on: train + val files of all five ETH/UCY scenes (no scene held out)
  use: the model for a new scene in metres; it has no test number, as no scene is left to test on
eth:
  file: eth.pt
  sha256: 707aaead7fb63733092938f11a2cf6c0cd1a7e59ef82fd3ff56e38b80051c478
  dataset: eth_ucy
  trained_on: leave-one-out, the train files of the other four scenes (eth held out for test)
  use: the paper-faithful SSAGCN of split eth (the paper row of every ETH/UCY table)
  source: {file: results/eth_ucy_test.json, split: eth, row: ssagcn}
  test: {k1: [0.91, 1.95], per_agent: [0.47, 0.78], joint: [0.61, 1.25]}
hotel:
  file: hotel.pt
  sha256: 8b49ed59ecd5b1370747dd19399acd13903605036f3ec4e665cc85fd77d8d4dd
  dataset: eth_ucy
  trained_on: leave-one-out, the train files of the other four scenes (hotel held out for test)
  use: the paper-faithful SSAGCN of split hotel (the paper row of every ETH/UCY table)
  source: {file: results/eth_ucy_test.json, split: hotel, row: ssagcn}
  test: {k1: [0.39, 0.74], per_agent: [0.17, 0.27], joint: [0.31, 0.58]}
univ:
  file: univ.pt
  sha256: a0e9a039490a2b725ee1e66a877b6b1451c5f7041ab7e116db73e71577fe6301
  dataset: eth_ucy
  trained_on: leave-one-out, the train files of the other four scenes (univ held out for test)
  use: the paper-faithful SSAGCN of split univ (the paper row of every ETH/UCY table)
  source: {file: results/eth_ucy_test.json, split: univ, row: ssagcn}
  test: {k1: [0.52, 1.14], per_agent: [0.24, 0.45], joint: [0.52, 1.13]}
zara1:
  file: zara1.pt
  sha256: 07e78aa0ac53b3cc06f895082102ae422c660de95bac86e64828938129ff68af
  dataset: eth_ucy
  trained_on: leave-one-out, the train files of the other four scenes (zara1 held out for test)
  use: the paper-faithful SSAGCN of split zara1 (the paper row of every ETH/UCY table)
  source: {file: results/eth_ucy_test.json, split: zara1, row: ssagcn}
  test: {k1: [0.46, 1.03], per_agent: [0.21, 0.39], joint: [0.38, 0.82]}
zara2:
  file: zara2.pt
  sha256: 679e57cc3bd5717d9ac9a5a4b5272ac739f789d206aa87b1940496d36e647331
  dataset: eth_ucy
  trained_on: leave-one-out, the train files of the other four scenes (zara2 held out for test)
  use: the paper-faithful SSAGCN of split zara2 (the paper row of every ETH/UCY table)
  source: {file: results/eth_ucy_test.json, split: zara2, row: ssagcn}
  test: {k1: [0.33, 0.73], per_agent: [0.17, 0.34], joint: [0.32, 0.72]}
eth_purposive:
  file: purposive/eth.pt
  sha256: e4d6c86a1c56925a6bbbdf37d4f9e4e4c04f3f2eeba7da3e9cbb6c4a4e7a4993
  dataset: eth_ucy
  trained_on: eth's model (frozen) + a learned purposive sampler on the same train files
  use: best-of-20 on split eth (not in the paper)
  source: {file: results/eth_ucy_purposive_test.json, split: eth, row: ssagcn_purposive}
  test: {k1: [0.91, 1.95], per_agent: [0.44, 0.69], joint: [0.58, 1.11]}
hotel_purposive:
  file: purposive/hotel.pt
  sha256: c20fc705b04fecb9c74a97c5ce36bb6747acf18445b7b3abab00162cb1df6460
  dataset: eth_ucy
  trained_on: hotel's model (frozen) + a learned purposive sampler on the same train files
  use: best-of-20 on split hotel (not in the paper)
  source: {file: results/eth_ucy_purposive_test.json, split: hotel, row: ssagcn_purposive}
  test: {k1: [0.39, 0.74], per_agent: [0.14, 0.20], joint: [0.28, 0.51]}
univ_purposive:
  file: purposive/univ.pt
  sha256: de76fe5a00594dc35e256f071241eb24569ffe39f997cde67d0ce8f3573502de
  dataset: eth_ucy
  trained_on: univ's model (frozen) + a learned purposive sampler on the same train files
  use: best-of-20 on split univ (not in the paper)
  source: {file: results/eth_ucy_purposive_test.json, split: univ, row: ssagcn_purposive}
  test: {k1: [0.52, 1.14], per_agent: [0.23, 0.41], joint: [0.51, 1.12]}
zara1_purposive:
  file: purposive/zara1.pt
  sha256: 557ab07da12618f43031033afba337d78bb5e34c2e090af7e7120e453fabcda5
  dataset: eth_ucy
  trained_on: zara1's model (frozen) + a learned purposive sampler on the same train files
  use: best-of-20 on split zara1 (not in the paper)
  source: {file: results/eth_ucy_purposive_test.json, split: zara1, row: ssagcn_purposive}
  test: {k1: [0.46, 1.03], per_agent: [0.18, 0.33], joint: [0.36, 0.78]}
zara2_purposive:
  file: purposive/zara2.pt
  sha256: 23e44a90285886ccdc3a44890281b6cb82440ddc6674c12307a07508e0633d9f
  dataset: eth_ucy
  trained_on: zara2's model (frozen) + a learned purposive sampler on the same train files
  use: best-of-20 on split zara2 (not in the paper)
  source: {file: results/eth_ucy_purposive_test.json, split: zara2, row: ssagcn_purposive}
  test: {k1: [0.33, 0.73], per_agent: [0.13, 0.24], joint: [0.29, 0.65]}
eth_goal:
  file: goal/eth.pt
  sha256: e440ef3111bfc0c561a25e797d19aa2ed2b01c941267664cacb7512268df6ef0
  dataset: eth_ucy
  trained_on: eth's agent-frame model (heading-frame inputs, frozen) + a scene-aware goal sampler on the same train files, reading each camera's walkable mask
  use: the best model of split eth (val-chosen, the default of ssagcn evaluate; not in the paper); needs the scene's walkable mask (--scene)
  source: {file: results/eth_ucy_test.json, split: eth, row: ssagcn_goal}
  val: {monitor: val/min_fde, score: 0.307}
  test: {k1: [0.92, 1.94], per_agent: [0.45, 0.73], joint: [0.62, 1.25]}
hotel_goal:
  file: goal/hotel.pt
  sha256: d32f81e8afdd992ff73e8018363c4517acc4fc656339e2cd494228e521c26c17
  dataset: eth_ucy
  trained_on: hotel's agent-frame model (heading-frame inputs, frozen) + a scene-aware goal sampler on the same train files, reading each camera's walkable mask
  use: the best model of split hotel (val-chosen, the default of ssagcn evaluate; not in the paper); needs the scene's walkable mask (--scene)
  source: {file: results/eth_ucy_test.json, split: hotel, row: ssagcn_goal}
  val: {monitor: val/min_fde, score: 0.321}
  test: {k1: [0.34, 0.63], per_agent: [0.13, 0.19], joint: [0.25, 0.46]}
univ_goal:
  file: goal/univ.pt
  sha256: 83d7a5acf5ba4a339ab2b87a8f66960f99f784904f3db8a30870af021de095ec
  dataset: eth_ucy
  trained_on: univ's agent-frame model (heading-frame inputs, frozen) + a scene-aware goal sampler on the same train files, reading each camera's walkable mask
  use: the best model of split univ (val-chosen, the default of ssagcn evaluate; not in the paper); needs the scene's walkable mask (--scene)
  source: {file: results/eth_ucy_test.json, split: univ, row: ssagcn_goal}
  val: {monitor: val/min_fde, score: 0.277}
  test: {k1: [0.52, 1.13], per_agent: [0.22, 0.39], joint: [0.52, 1.14]}
zara1_goal:
  file: goal/zara1.pt
  sha256: 43f70a42ec45ee5235b22990705224538a0510d549f1d80a62b51ebfab70a518
  dataset: eth_ucy
  trained_on: zara1's agent-frame model (heading-frame inputs, frozen) + a scene-aware goal sampler on the same train files, reading each camera's walkable mask
  use: the best model of split zara1 (val-chosen, the default of ssagcn evaluate; not in the paper); needs the scene's walkable mask (--scene)
  source: {file: results/eth_ucy_test.json, split: zara1, row: ssagcn_goal}
  val: {monitor: val/min_fde, score: 0.318}
  test: {k1: [0.42, 0.91], per_agent: [0.18, 0.32], joint: [0.36, 0.76]}
zara2_goal:
  file: goal/zara2.pt
  sha256: 104f101dffff546043b9538385c616e92c0041f994cbc5c12ad510e41a4736b7
  dataset: eth_ucy
  trained_on: zara2's agent-frame model (heading-frame inputs, frozen) + a scene-aware goal sampler on the same train files, reading each camera's walkable mask
  use: the best model of split zara2 (val-chosen, the default of ssagcn evaluate; not in the paper); needs the scene's walkable mask (--scene)
  source: {file: results/eth_ucy_test.json, split: zara2, row: ssagcn_goal}
  val: {monitor: val/min_fde, score: 0.328}
  test: {k1: [0.32, 0.71], per_agent: [0.14, 0.24], joint: [0.28, 0.60]}
eth_scene:
  file: scene/eth.pt
  sha256: 7aede7389913438ddfa549659121e58a04e0dd00de3486f73bcc23e87cfef5d2
  dataset: eth_ucy
  trained_on: leave-one-out like eth, with the paper's scene branch (Eq. 7-10) reading the walkable mask in metres
  use: paper Table 1; reads the scene's walkable mask (--scene FOLDER)
  source: {file: results/eth_ucy_scene_test.json, split: eth, row: ssagcn_scene}
  test: {k1: [0.95, 2.03], per_agent: [0.50, 0.86], joint: [0.64, 1.34]}
hotel_scene:
  file: scene/hotel.pt
  sha256: e5e81266faa1703dd14979bd6ec7736b388dc1c6ff684f671f62b3aa2323918e
  dataset: eth_ucy
  trained_on: leave-one-out like hotel, with the paper's scene branch (Eq. 7-10) reading the walkable mask in metres
  use: paper Table 1; reads the scene's walkable mask (--scene FOLDER)
  source: {file: results/eth_ucy_scene_test.json, split: hotel, row: ssagcn_scene}
  test: {k1: [0.40, 0.75], per_agent: [0.17, 0.28], joint: [0.30, 0.58]}
univ_scene:
  file: scene/univ.pt
  sha256: b8ee81b2d96f585bb8eccb2024c7a7f26b44ed0355ed0d00c148905189413ced
  dataset: eth_ucy
  trained_on: leave-one-out like univ, with the paper's scene branch (Eq. 7-10) reading the walkable mask in metres
  use: paper Table 1; reads the scene's walkable mask (--scene FOLDER)
  source: {file: results/eth_ucy_scene_test.json, split: univ, row: ssagcn_scene}
  test: {k1: [0.52, 1.14], per_agent: [0.24, 0.44], joint: [0.52, 1.13]}
zara1_scene:
  file: scene/zara1.pt
  sha256: 339ff4e919d3a44e144803b3c8eaff1492f8dc77863757635103c3ba66e74d50
  dataset: eth_ucy
  trained_on: leave-one-out like zara1, with the paper's scene branch (Eq. 7-10) reading the walkable mask in metres
  use: paper Table 1; reads the scene's walkable mask (--scene FOLDER)
  source: {file: results/eth_ucy_scene_test.json, split: zara1, row: ssagcn_scene}
  test: {k1: [0.45, 1.00], per_agent: [0.20, 0.39], joint: [0.37, 0.78]}
zara2_scene:
  file: scene/zara2.pt
  sha256: 4aa78c310fdf8169d99586fd3d54dd58a5af8e68a4b3a18d4b610ee6b98f7040
  dataset: eth_ucy
  trained_on: leave-one-out like zara2, with the paper's scene branch (Eq. 7-10) reading the walkable mask in metres
  use: paper Table 1; reads the scene's walkable mask (--scene FOLDER)
  source: {file: results/eth_ucy_scene_test.json, split: zara2, row: ssagcn_scene}
  test: {k1: [0.33, 0.73], per_agent: [0.17, 0.33], joint: [0.32, 0.70]}
sdd:
  file: sdd.pt
  sha256: 0fac8d09233c5d5abba13594d74c7acbb57d51fabdb449693e9a83efb0af51ae
  dataset: sdd
  trained_on: Stanford Drone Dataset, TrajNet train videos (val videos held out for selection)
  use: the paper-faithful SSAGCN on SDD, in pixels (the paper row of every SDD table)
  source: {file: results/reproduce/table3.json, split: sdd, row: ssagcn}
  test: {k1: [18.22, 36.66], per_agent: [9.27, 16.22], joint: [11.47, 23.01]}
sdd_purposive:
  file: sdd_purposive.pt
  sha256: 48d962f713fbdabe3d9dacadcb9dd4136937359bcb276c46aef4b1bfc4c2a24f
  dataset: sdd
  trained_on: sdd's model (frozen) + a learned purposive sampler on the same train videos
  use: best-of-20 on SDD without a scene map (not in the paper)
  source: {file: results/reproduce/table3.json, split: sdd, row: ssagcn_purposive}
  test: {k1: [18.22, 36.66], per_agent: [8.02, 12.82], joint: [10.37, 20.24]}
sdd_goal:
  file: sdd_goal.pt
  sha256: 96f5fd44c9c8f04a18008036902a3d53aab82ca36c18a2c2e2262a9e0d293ad3
  dataset: sdd
  trained_on: sdd's model (frozen) + a scene-aware goal sampler (four heatmaps, seeds 0-3) on the train videos' stitched tracks
  use: the best SDD model (val-chosen, the default of ssagcn evaluate --dataset sdd; not in the paper); needs the scene's walkable mask (--scene)
  source: {file: results/reproduce/table3.json, split: sdd, row: ssagcn_goal}
  val: {monitor: val/min_fde, score: 16.87}
  test: {k1: [17.51, 34.48], per_agent: [7.45, 11.53], joint: [9.70, 18.52]}
sdd_goal_fast:
  file: sdd_goal_fast.pt
  sha256: 1ecc5cd3b0db61d85d08697aa7d4a873f383d52d28ee99ccebb0051f60ec1e20
  dataset: sdd
  trained_on: sdd's model (frozen) + one narrow heatmap (width 32) that learned the heatmap of the two-member sdd_goal of its time (goal.teacher=sdd_goal, seed 2) on the train videos' stitched tracks
  use: a lighter sdd_goal (chosen on val by the rule in docs/experiments.md; 1.9-2.3x faster than the four-member sdd_goal on SDD val in two benchmark runs, 0.23 px worse per-agent FDE on test); needs the scene's walkable mask (--scene)
  source: {file: results/sdd_goal_fast_test.json, split: sdd, row: ssagcn_goal_fast}
  val: {monitor: val/min_fde, score: 17.32}
  test: {k1: [17.60, 34.63], per_agent: [7.57, 11.76], joint: [9.91, 19.04]}
sdd_goal_rt:
  file: sdd_goal_rt.pt
  sha256: e1742a3846299a22110c69850cce3b2c4e3444c3caf5ad72ed08ddacbcf0ba31
  dataset: sdd
  trained_on: sdd's model (frozen) + one width-16 heatmap on a 16 x 16 grid that places its 20 goals itself (goal.slots=20, goal.place=learned, no k-means), distilled from sdd_goal_fast (seed 2) on the train videos' stitched tracks
  use: the real-time goal sampler (chosen on val by the rule in docs/experiments.md; 2.7-5.5x scene_halton on SDD val and a streaming update at 50 pedestrians of p99 16.3-19.5 ms in the five judged runs with a quiet same-run reference, so issue 21's p99 target of 20 ms is met in that window with little room, and not in two later judged windows with the same update cost (15.7-21.4 and 15.6-24.6 ms), see docs/speed.md; K must be 20); needs the scene's walkable mask (--scene)
  source: {file: results/sdd_goal_rt_test.json, split: sdd, row: ssagcn_goal_rt}
  val: {monitor: val/min_fde, score: 18.55}
  test: {k1: [17.75, 35.02], per_agent: [7.97, 12.88], joint: [10.14, 19.71]}
sdd_scene:
  file: sdd_scene.pt
  sha256: 5dda7e6f3ea67a4c58a6cfd773816a28a93ce63a7223b97211eecd54e0966d3d
  dataset: sdd
  trained_on: like sdd, with the paper's scene branch (Eq. 7-10) on the reference images
  use: SDD with the scene branch; reads the scene's reference image (--scene FOLDER with reference.png; the scene extra)
  source: {file: results/sdd_scene_test.json, split: sdd, row: ssagcn_scene}
  test: {k1: [17.93, 36.01], per_agent: [9.45, 16.66], joint: [11.58, 23.15]}
