# The model zoo: every model `ssagcn models` lists and `--pretrained NAME` / `load_model(NAME)` load.
# file: under ssagcn/assets/checkpoints; sha256: of that file (tests/test_zoo.py checks both).
# test: headline numbers of the file on its held-out test split, copied from `source` (the results
# file, with the command that made it); the same test checks them against that file.
# Units, time step, sampler and the val score the model was selected on are read from the file itself.
eth_ucy:
  file: eth_ucy.pt
  sha256: cb1d9540c3e27346584c352b10f528b155d44dcd252085e5111d2b3938023248
  dataset: eth_ucy
  trained_on: train + val files of all five ETH/UCY scenes (no scene held out)
  use: the model for a new scene in metres; it has no test number, as no scene is left to test on
eth:
  file: eth.pt
  sha256: 15dccee27921c46c7f10e61b04afcaa9289f2ff2f1888332b24cd0eb0e331f86
  dataset: eth_ucy
  trained_on: leave-one-out, the train files of the other four scenes (eth held out for test)
  use: the benchmark model of split eth
  source: {file: results/eth_ucy_test.json, split: eth, row: ssagcn}
  test: {k1: [0.91, 1.95], per_agent: [0.47, 0.78], joint: [0.61, 1.25]}
hotel:
  file: hotel.pt
  sha256: b43439710352e87700315adb1dc47a204c526aa1a0dcfbd4708abab753cd62b7
  dataset: eth_ucy
  trained_on: leave-one-out, the train files of the other four scenes (hotel held out for test)
  use: the benchmark model of split hotel
  source: {file: results/eth_ucy_test.json, split: hotel, row: ssagcn}
  test: {k1: [0.39, 0.74], per_agent: [0.17, 0.27], joint: [0.31, 0.58]}
univ:
  file: univ.pt
  sha256: 8d835aadf34789b4962d7100f2f509f63c780e05f442f9c5d0955749e2024864
  dataset: eth_ucy
  trained_on: leave-one-out, the train files of the other four scenes (univ held out for test)
  use: the benchmark model of split univ
  source: {file: results/eth_ucy_test.json, split: univ, row: ssagcn}
  test: {k1: [0.52, 1.14], per_agent: [0.24, 0.45], joint: [0.52, 1.13]}
zara1:
  file: zara1.pt
  sha256: 4355e7ee3cf37f514a3fd83967f3db4c1a18050f75b1c551964b844f2470b338
  dataset: eth_ucy
  trained_on: leave-one-out, the train files of the other four scenes (zara1 held out for test)
  use: the benchmark model of split zara1
  source: {file: results/eth_ucy_test.json, split: zara1, row: ssagcn}
  test: {k1: [0.46, 1.03], per_agent: [0.21, 0.39], joint: [0.38, 0.82]}
zara2:
  file: zara2.pt
  sha256: a9113ca484b6c44a5a51d7996d80b4bc1fa8336042c161239ec7ab606ab5b5f9
  dataset: eth_ucy
  trained_on: leave-one-out, the train files of the other four scenes (zara2 held out for test)
  use: the benchmark model of split zara2
  source: {file: results/eth_ucy_test.json, split: zara2, row: ssagcn}
  test: {k1: [0.33, 0.73], per_agent: [0.17, 0.34], joint: [0.32, 0.72]}
eth_purposive:
  file: purposive/eth.pt
  sha256: b5ee30492db4651a18cf9fbf1fdb777dc76bdf8aff8b7d9c99488eb3c0028b08
  dataset: eth_ucy
  trained_on: eth's model (frozen) + a learned purposive sampler on the same train files
  use: best-of-20 on split eth (not in the paper)
  source: {file: results/eth_ucy_purposive_test.json, split: eth, row: ssagcn_purposive}
  test: {k1: [0.91, 1.95], per_agent: [0.44, 0.69], joint: [0.58, 1.11]}
hotel_purposive:
  file: purposive/hotel.pt
  sha256: 20a4fe1e9a91be45ec11e6f1ccf05b6b808cb8353ceac3366e1576e7baac57f3
  dataset: eth_ucy
  trained_on: hotel's model (frozen) + a learned purposive sampler on the same train files
  use: best-of-20 on split hotel (not in the paper)
  source: {file: results/eth_ucy_purposive_test.json, split: hotel, row: ssagcn_purposive}
  test: {k1: [0.39, 0.74], per_agent: [0.14, 0.20], joint: [0.28, 0.51]}
univ_purposive:
  file: purposive/univ.pt
  sha256: 28825963a73343547d525a4461f14a62cd4df7fe0fe9ef01bdd06936b12efda6
  dataset: eth_ucy
  trained_on: univ's model (frozen) + a learned purposive sampler on the same train files
  use: best-of-20 on split univ (not in the paper)
  source: {file: results/eth_ucy_purposive_test.json, split: univ, row: ssagcn_purposive}
  test: {k1: [0.52, 1.14], per_agent: [0.23, 0.41], joint: [0.51, 1.12]}
zara1_purposive:
  file: purposive/zara1.pt
  sha256: 2db95fd9c25a748a6df780d8e3468ca8a43a96ba6d958b455f54acf5e785f7e1
  dataset: eth_ucy
  trained_on: zara1's model (frozen) + a learned purposive sampler on the same train files
  use: best-of-20 on split zara1 (not in the paper)
  source: {file: results/eth_ucy_purposive_test.json, split: zara1, row: ssagcn_purposive}
  test: {k1: [0.46, 1.03], per_agent: [0.18, 0.33], joint: [0.36, 0.78]}
zara2_purposive:
  file: purposive/zara2.pt
  sha256: af133ab60fc79e4f7632649750f414acf2fb14fbe1f1f7768b9d1f3a2cf400e1
  dataset: eth_ucy
  trained_on: zara2's model (frozen) + a learned purposive sampler on the same train files
  use: best-of-20 on split zara2 (not in the paper)
  source: {file: results/eth_ucy_purposive_test.json, split: zara2, row: ssagcn_purposive}
  test: {k1: [0.33, 0.73], per_agent: [0.13, 0.24], joint: [0.29, 0.65]}
eth_scene:
  file: scene/eth.pt
  sha256: 2a094d7a870856e8496a92baa19cbb501c64204683cba24561de6d34584f960b
  dataset: eth_ucy
  trained_on: leave-one-out like eth, with the paper's scene branch (Eq. 7-10)
  use: paper Table 1 (needs scene images; evaluate only)
  source: {file: results/eth_ucy_scene_test.json, split: eth, row: ssagcn_scene}
  test: {k1: [0.95, 1.98], per_agent: [0.48, 0.84], joint: [0.66, 1.35]}
hotel_scene:
  file: scene/hotel.pt
  sha256: 5fb76db817860b09d93fa21403e5ce327bacae14fa99e7ca6d7e6555f103c90e
  dataset: eth_ucy
  trained_on: leave-one-out like hotel, with the paper's scene branch (Eq. 7-10)
  use: paper Table 1 (needs scene images; evaluate only)
  source: {file: results/eth_ucy_scene_test.json, split: hotel, row: ssagcn_scene}
  test: {k1: [0.42, 0.80], per_agent: [0.20, 0.35], joint: [0.34, 0.66]}
univ_scene:
  file: scene/univ.pt
  sha256: 5a7d76ffdb9d33a980aa49128c84b0a265d779bedabe27552a36eacaa63ab299
  dataset: eth_ucy
  trained_on: leave-one-out like univ, with the paper's scene branch (Eq. 7-10)
  use: paper Table 1 (needs scene images; evaluate only)
  source: {file: results/eth_ucy_scene_test.json, split: univ, row: ssagcn_scene}
  test: {k1: [0.54, 1.15], per_agent: [0.29, 0.55], joint: [0.55, 1.17]}
zara1_scene:
  file: scene/zara1.pt
  sha256: 8c3d296ab90859f98ae6aafc2f48beb5b12a51b1f69f57ef17b9e6179336ae2c
  dataset: eth_ucy
  trained_on: leave-one-out like zara1, with the paper's scene branch (Eq. 7-10)
  use: paper Table 1 (needs scene images; evaluate only)
  source: {file: results/eth_ucy_scene_test.json, split: zara1, row: ssagcn_scene}
  test: {k1: [0.54, 1.19], per_agent: [0.24, 0.46], joint: [0.39, 0.82]}
zara2_scene:
  file: scene/zara2.pt
  sha256: 7fd4e0e0b74d6a53534e6b183934128c33b0ea3ae359d47b6b1ee3ea7a731f79
  dataset: eth_ucy
  trained_on: leave-one-out like zara2, with the paper's scene branch (Eq. 7-10)
  use: paper Table 1 (needs scene images; evaluate only)
  source: {file: results/eth_ucy_scene_test.json, split: zara2, row: ssagcn_scene}
  test: {k1: [0.34, 0.74], per_agent: [0.18, 0.34], joint: [0.32, 0.68]}
sdd:
  file: sdd.pt
  sha256: 638c8c3742116fa8ee27c068f1e50d5c5d0e29cb300e7ec5f4be219e8bb7a265
  dataset: sdd
  trained_on: Stanford Drone Dataset, TrajNet train videos (val videos held out for selection)
  use: the paper-faithful SSAGCN on SDD, in pixels
  source: {file: results/reproduce/table3.json, split: sdd, row: ssagcn}
  test: {k1: [18.22, 36.66], per_agent: [9.27, 16.22], joint: [11.47, 23.01]}
sdd_purposive:
  file: sdd_purposive.pt
  sha256: ad9cd4c7a18926713a1b5bcaf8eef5a6d8fcd6370e30f1ec59ab16ab684f3ece
  dataset: sdd
  trained_on: sdd's model (frozen) + a learned purposive sampler on the same train videos
  use: best-of-20 on SDD without a scene map (not in the paper)
  source: {file: results/reproduce/table3.json, split: sdd, row: ssagcn_purposive}
  test: {k1: [18.22, 36.66], per_agent: [8.02, 12.82], joint: [10.37, 20.24]}
sdd_goal:
  file: sdd_goal.pt
  sha256: 42185fb81a4bf35acf2ea6e98bfccd19667e08d06bccd88be6a3aba71f356029
  dataset: sdd
  trained_on: sdd's model (frozen) + a scene-aware goal sampler (two heatmaps, seeds 2 and 3) on the train videos' stitched tracks
  use: the best SDD model for best-of-20; needs the walkable mask of the scene (--scene)
  source: {file: results/reproduce/table3.json, split: sdd, row: ssagcn_goal}
  val: {monitor: val/min_fde, score: 17.09, source: experiments/results/selection/sdd_goal_stitch4_seeds2_3.md}
  test: {k1: [18.22, 36.66], per_agent: [7.48, 11.55], joint: [9.49, 18.02]}
sdd_scene:
  file: sdd_scene.pt
  sha256: fe48c9ae10d829dff9dd34943024586531bcbbe859853ff69e824e7fe6f045b1
  dataset: sdd
  trained_on: like sdd, with the paper's scene branch (Eq. 7-10) on the reference images
  use: SDD with the scene branch (needs scene images; evaluate only)
  source: {file: results/sdd_scene_test.json, split: sdd, row: ssagcn_scene}
  test: {k1: [17.93, 36.01], per_agent: [9.45, 16.66], joint: [11.58, 23.15]}
