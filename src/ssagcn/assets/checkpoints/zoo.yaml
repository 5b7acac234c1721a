# The model zoo: every model `ssagcn models` lists and `--pretrained NAME` / `load_model(NAME)` load.
# file: under ssagcn/assets/checkpoints; sha256: of that file (tests/test_zoo.py checks both).
# test: headline numbers of the file on its held-out test split, copied from `source` (the results
# file, with the command that made it); the same test checks them against that file.
# Units, time step, sampler and the val score the model was selected on are read from the file itself.
eth_ucy:
  file: eth_ucy.pt
  sha256: 087eaaeae1c397ca176d8c29995151468893b4651e8fda51771a4a344f17fc59
  dataset: eth_ucy
  trained_on: train + val files of all five ETH/UCY scenes (no scene held out)
  use: the model for a new scene in metres; it has no test number, as no scene is left to test on
eth:
  file: eth.pt
  sha256: f976725525aeba2bc9a82798e917a4819181b8a0e5ba96f234a24eecdbd97da2
  dataset: eth_ucy
  trained_on: leave-one-out, the train files of the other four scenes (eth held out for test)
  use: the benchmark model of split eth
  source: {file: results/eth_ucy_test.json, split: eth, row: ssagcn}
  test: {k1: [0.91, 1.95], per_agent: [0.47, 0.78], joint: [0.61, 1.25]}
hotel:
  file: hotel.pt
  sha256: 71d9cfea66782a437782be3650bd87cb651a17a734dfafe0b4c92c5c5c53f559
  dataset: eth_ucy
  trained_on: leave-one-out, the train files of the other four scenes (hotel held out for test)
  use: the benchmark model of split hotel
  source: {file: results/eth_ucy_test.json, split: hotel, row: ssagcn}
  test: {k1: [0.39, 0.74], per_agent: [0.17, 0.27], joint: [0.31, 0.58]}
univ:
  file: univ.pt
  sha256: ba7cee58d37b9a71494bc670c33f02db9ea3e58d82ad845eec1be9540068a514
  dataset: eth_ucy
  trained_on: leave-one-out, the train files of the other four scenes (univ held out for test)
  use: the benchmark model of split univ
  source: {file: results/eth_ucy_test.json, split: univ, row: ssagcn}
  test: {k1: [0.52, 1.14], per_agent: [0.24, 0.45], joint: [0.52, 1.13]}
zara1:
  file: zara1.pt
  sha256: 73c0699161f40b4f7aa1832186fc8aa9f4d18ba8e86c7ffc7804756d278e949a
  dataset: eth_ucy
  trained_on: leave-one-out, the train files of the other four scenes (zara1 held out for test)
  use: the benchmark model of split zara1
  source: {file: results/eth_ucy_test.json, split: zara1, row: ssagcn}
  test: {k1: [0.46, 1.03], per_agent: [0.21, 0.39], joint: [0.38, 0.82]}
zara2:
  file: zara2.pt
  sha256: a481a76e15b082c9dac0cc4ba08329f01680e4c924fa7ca24d3f5f7c2fc60590
  dataset: eth_ucy
  trained_on: leave-one-out, the train files of the other four scenes (zara2 held out for test)
  use: the benchmark model of split zara2
  source: {file: results/eth_ucy_test.json, split: zara2, row: ssagcn}
  test: {k1: [0.33, 0.73], per_agent: [0.17, 0.34], joint: [0.32, 0.72]}
eth_purposive:
  file: purposive/eth.pt
  sha256: c979dad085150e0f641614af8cdd8835f4e77ecdfa58728f60dbea7387fc96ca
  dataset: eth_ucy
  trained_on: eth's model (frozen) + a learned purposive sampler on the same train files
  use: best-of-20 on split eth (not in the paper)
  source: {file: results/eth_ucy_purposive_test.json, split: eth, row: ssagcn_purposive}
  test: {k1: [0.91, 1.95], per_agent: [0.44, 0.69], joint: [0.58, 1.11]}
hotel_purposive:
  file: purposive/hotel.pt
  sha256: 801a3f24e99ce81a574a59677822daec4077f86329049fccc649037d3c421b04
  dataset: eth_ucy
  trained_on: hotel's model (frozen) + a learned purposive sampler on the same train files
  use: best-of-20 on split hotel (not in the paper)
  source: {file: results/eth_ucy_purposive_test.json, split: hotel, row: ssagcn_purposive}
  test: {k1: [0.39, 0.74], per_agent: [0.14, 0.20], joint: [0.28, 0.51]}
univ_purposive:
  file: purposive/univ.pt
  sha256: 492426b8af9400e389a39c8026386665231a1b2c4f21f0262fe3c0ca43a3732f
  dataset: eth_ucy
  trained_on: univ's model (frozen) + a learned purposive sampler on the same train files
  use: best-of-20 on split univ (not in the paper)
  source: {file: results/eth_ucy_purposive_test.json, split: univ, row: ssagcn_purposive}
  test: {k1: [0.52, 1.14], per_agent: [0.23, 0.41], joint: [0.51, 1.12]}
zara1_purposive:
  file: purposive/zara1.pt
  sha256: 3b6370dcdbeab6dc0ade36f540a0f6f25be1acadb63e7c00b9afa42803bd2a08
  dataset: eth_ucy
  trained_on: zara1's model (frozen) + a learned purposive sampler on the same train files
  use: best-of-20 on split zara1 (not in the paper)
  source: {file: results/eth_ucy_purposive_test.json, split: zara1, row: ssagcn_purposive}
  test: {k1: [0.46, 1.03], per_agent: [0.18, 0.33], joint: [0.36, 0.78]}
zara2_purposive:
  file: purposive/zara2.pt
  sha256: bec7a0af37de8826326de7304ca732b7c6542d87fb7b71309d8384e65d9b4cfd
  dataset: eth_ucy
  trained_on: zara2's model (frozen) + a learned purposive sampler on the same train files
  use: best-of-20 on split zara2 (not in the paper)
  source: {file: results/eth_ucy_purposive_test.json, split: zara2, row: ssagcn_purposive}
  test: {k1: [0.33, 0.73], per_agent: [0.13, 0.24], joint: [0.29, 0.65]}
eth_scene:
  file: scene/eth.pt
  sha256: e6c154b286d663360f62efdfaa8ee081460dd7aad458fb82a050675599ae6937
  dataset: eth_ucy
  trained_on: leave-one-out like eth, with the paper's scene branch (Eq. 7-10)
  use: paper Table 1 (needs scene images; evaluate only)
  source: {file: results/eth_ucy_scene_test.json, split: eth, row: ssagcn_scene}
  test: {k1: [0.95, 1.98], per_agent: [0.48, 0.84], joint: [0.66, 1.35]}
hotel_scene:
  file: scene/hotel.pt
  sha256: 1ab4aed808ac6e383a3261eb5e93b2745728e279ead0a855a8bc23f615e87d7e
  dataset: eth_ucy
  trained_on: leave-one-out like hotel, with the paper's scene branch (Eq. 7-10)
  use: paper Table 1 (needs scene images; evaluate only)
  source: {file: results/eth_ucy_scene_test.json, split: hotel, row: ssagcn_scene}
  test: {k1: [0.42, 0.80], per_agent: [0.20, 0.35], joint: [0.34, 0.66]}
univ_scene:
  file: scene/univ.pt
  sha256: 43b78670346f94f8fb4b7fea21efb06889ed4f11303262db1517089dd50ec287
  dataset: eth_ucy
  trained_on: leave-one-out like univ, with the paper's scene branch (Eq. 7-10)
  use: paper Table 1 (needs scene images; evaluate only)
  source: {file: results/eth_ucy_scene_test.json, split: univ, row: ssagcn_scene}
  test: {k1: [0.54, 1.15], per_agent: [0.29, 0.55], joint: [0.55, 1.17]}
zara1_scene:
  file: scene/zara1.pt
  sha256: b6ab5b294d26c7a5f89aaaa4b7fa9c7b4878e5a6f19b2edcb231ba9a88cc9b14
  dataset: eth_ucy
  trained_on: leave-one-out like zara1, with the paper's scene branch (Eq. 7-10)
  use: paper Table 1 (needs scene images; evaluate only)
  source: {file: results/eth_ucy_scene_test.json, split: zara1, row: ssagcn_scene}
  test: {k1: [0.54, 1.19], per_agent: [0.24, 0.46], joint: [0.39, 0.82]}
zara2_scene:
  file: scene/zara2.pt
  sha256: f44c50b0b947e6e385a57ba6077641bbf09173cf1e91ade2d06a598f56cc80f4
  dataset: eth_ucy
  trained_on: leave-one-out like zara2, with the paper's scene branch (Eq. 7-10)
  use: paper Table 1 (needs scene images; evaluate only)
  source: {file: results/eth_ucy_scene_test.json, split: zara2, row: ssagcn_scene}
  test: {k1: [0.34, 0.74], per_agent: [0.18, 0.34], joint: [0.32, 0.68]}
sdd:
  file: sdd.pt
  sha256: bf3bb79cbddd74ebc27b34f29683715b12e2967fd5a99ea7edf7a5e03e280fa6
  dataset: sdd
  trained_on: Stanford Drone Dataset, TrajNet train videos (val videos held out for selection)
  use: the paper-faithful SSAGCN on SDD, in pixels
  source: {file: results/reproduce/table3.json, split: sdd, row: ssagcn}
  test: {k1: [18.22, 36.66], per_agent: [9.27, 16.22], joint: [11.47, 23.01]}
sdd_purposive:
  file: sdd_purposive.pt
  sha256: cb96ca8ccc1bb28761eae33c10a5677f1146afa1a6c26489dc43b2dcd25af65b
  dataset: sdd
  trained_on: sdd's model (frozen) + a learned purposive sampler on the same train videos
  use: best-of-20 on SDD without a scene map (not in the paper)
  source: {file: results/reproduce/table3.json, split: sdd, row: ssagcn_purposive}
  test: {k1: [18.22, 36.66], per_agent: [8.02, 12.82], joint: [10.37, 20.24]}
sdd_goal:
  file: sdd_goal.pt
  sha256: 1c4adbb9c2a8a72bf95f83eda6686defd9537674313824bbe090cc15101be9c4
  dataset: sdd
  trained_on: sdd's model (frozen) + a scene-aware goal sampler (two heatmaps, seeds 2 and 3) on the train videos' stitched tracks
  use: the best SDD model for best-of-20; needs the walkable mask of the scene (--scene)
  source: {file: results/reproduce/table3.json, split: sdd, row: ssagcn_goal}
  val: {monitor: val/min_fde, score: 17.09, source: experiments/results/selection/sdd_goal_stitch4_seeds2_3.md}
  test: {k1: [18.22, 36.66], per_agent: [7.48, 11.55], joint: [9.49, 18.02]}
sdd_scene:
  file: sdd_scene.pt
  sha256: 4c6de9a274b61c6fd446a8602b4cf7e0ac63245ad0cf865b4d450eb63ddb9631
  dataset: sdd
  trained_on: like sdd, with the paper's scene branch (Eq. 7-10) on the reference images
  use: SDD with the scene branch (needs scene images; evaluate only)
  source: {file: results/sdd_scene_test.json, split: sdd, row: ssagcn_scene}
  test: {k1: [17.93, 36.01], per_agent: [9.45, 16.66], joint: [11.58, 23.15]}
