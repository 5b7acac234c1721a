"""`ssagcn reproduce`: the collision rule, the variant registry and the retraining plan."""

import json

import pytest
import torch

from ssagcn.config import CONFIG_DIR, load_config
from ssagcn.sampling import GOAL
from ssagcn.evaluation.reproduce import TABLES, THETAS, VARIANTS, collision_rate, plan


def test_collision_rate_hand_computed():
    # 3 agents, 2 steps: agents 0 and 1 are 0.05 m apart at step 1 only; agent 2 is far away
    traj = torch.tensor([[[[0.0, 0.0], [1.0, 0.0], [5.0, 5.0]],
                          [[0.0, 0.0], [0.05, 0.0], [5.0, 5.0]]]])
    mask = torch.ones(1, 3, dtype=torch.bool)
    assert collision_rate(traj, mask) == (2, 3)
    # a padded agent on top of agent 2 does not count
    traj = torch.cat([traj, traj[:, :, 2:3]], dim=2)
    mask = torch.tensor([[True, True, True, False]])
    assert collision_rate(traj, mask) == (2, 3)
    # exactly at the threshold is not a collision (strictly closer than 0.1 m)
    traj2 = torch.tensor([[[[0.0, 0.0], [0.1, 0.0]]]])
    assert collision_rate(traj2, torch.ones(1, 2, dtype=torch.bool)) == (0, 2)


@pytest.mark.parametrize("name", sorted(VARIANTS))
def test_every_variant_has_a_valid_config(name):
    v = VARIANTS[name]
    cfg = load_config(CONFIG_DIR / "eth.yaml", list(v.overrides), layers=v.layers())
    if name.startswith("fssa_"):
        flags = tuple(c == "1" for c in name.split("_")[1])
        assert (cfg.graph.use_speed, cfg.graph.use_direction, cfg.graph.use_distance) == flags
    if name.startswith("theta_"):
        assert cfg.graph.theta == pytest.approx(float(name.split("_")[1]))
    # ablation-only variants share one (shorter) schedule; Table 1 rows use the full one
    expected = 150 if not v.ablation_schedule else load_config(layers=[CONFIG_DIR / "presets" / "ablation.yaml"]).train.epochs
    assert cfg.train.epochs == expected


def test_tables_compare_like_with_like():
    for table in ("table5", "table6", "fig5"):
        assert all(VARIANTS[n].ablation_schedule for n in TABLES[table])
    assert not any(VARIANTS[n].ablation_schedule for n in TABLES["table1"])
    assert len(TABLES["table6"]) == 8 and len(TABLES["fig5"]) == len(THETAS) == 7
    # theta 0.10 in Fig. 5 is the all-factors row of Table 6: trained once
    assert VARIANTS["theta_0.10"].checkpoint("eth") == VARIANTS["fssa_111"].checkpoint("eth")


def test_plan_lists_the_models_not_yet_retrained_once(tmp_path):
    """--retrain trains under --run-dir what is not finished there (the shipped files do not count,
    and are never written): theta 0.10 is fssa_111, trained once; --force trains all again."""
    runs = tmp_path / "runs"
    todo = plan(["fssa_111", "theta_0.10"], ["eth", "hotel"], runs)
    assert [(v.name, s) for v, s in todo] == [("fssa_111", "eth"), ("fssa_111", "hotel")]
    assert VARIANTS["fssa_111"].checkpoint("eth").is_file()  # shipped, yet planned: it is not retrained here
    done = VARIANTS["fssa_111"].retrained(runs, "eth")
    assert done == runs / "fssa_111" / "eth" / "model.pt"
    done.parent.mkdir(parents=True)
    done.write_bytes(b"x")
    assert [(v.name, s) for v, s in plan(["fssa_111"], ["eth", "hotel"], runs)] == [("fssa_111", "hotel")]
    assert len(plan(["fssa_111"], ["eth", "hotel"], runs, force=True)) == 2
    # a table reads the retrained models where every split of it is retrained, else the shipped ones
    from ssagcn.evaluation.reproduce import _variant_pattern

    v = VARIANTS["fssa_111"]
    assert _variant_pattern(v, ["eth"], runs) == str(runs / "fssa_111" / "{split}" / "model.pt")
    assert _variant_pattern(v, ["eth", "hotel"], runs) == str(v.checkpoint("{split}"))
    assert _variant_pattern(v, ["eth"], None) == str(v.checkpoint("{split}"))


def test_retrain_writes_into_the_run_folder_never_the_package(tmp_path, monkeypatch):
    """reproduce --retrain --force exports each model into --run-dir and builds the table from it,
    naming it; the shipped file is untouched (before: it was replaced in the installed package)."""
    import ssagcn.evaluation.reproduce as rp
    import ssagcn.training.trainer as trainer
    from ssagcn.cli import main
    from ssagcn.io.checksums import sha256_file as sha256

    shipped = VARIANTS["stgcnn_kernel"].checkpoint("hotel")
    before = sha256(shipped)
    trained = []

    def fake_train(cfg, out_dir, progress=True, export_path=None, **kw):  # the shipped weights, "retrained"
        trained.append((cfg.graph.kernel, export_path))
        export_path.parent.mkdir(parents=True, exist_ok=True)
        export_path.write_bytes(shipped.read_bytes())

    monkeypatch.setattr(trainer, "train", fake_train)
    runs, out = tmp_path / "runs", tmp_path / "tables"
    assert main(["-q", "reproduce", "--only", "table5", "--split", "hotel", "--seed", "0", "--retrain", "--force",
                 "--variant", "stgcnn_kernel", "--run-dir", str(runs), "--out-dir", str(out), "--no-progress"]) == 0
    assert trained == [("stgcnn", runs / "stgcnn_kernel" / "hotel" / "model.pt")]
    assert sha256(shipped) == before
    table = json.loads((out / "table5.json").read_text())
    assert table["retrained"] == ["stgcnn_kernel"] and "--retrain" in table["command"]
    assert table["models"]["stgcnn_kernel"]["hotel"]["checkpoint"].endswith("stgcnn_kernel/hotel/model.pt")
    assert "Retrained under" in (out / "table5.md").read_text().splitlines()[0]
    # without --retrain the run folder is not read: the shipped models
    assert main(["-q", "reproduce", "--only", "table5", "--split", "hotel", "--seed", "0", "--out-dir", str(out)]) == 0
    table = json.loads((out / "table5.json").read_text())
    assert table["retrained"] == [] and table["models"]["stgcnn_kernel"]["hotel"]["checkpoint"] == rp.display_path(shipped)


def test_retrain_sdd_trains_only_the_missing_samplers(tmp_path, monkeypatch):
    """`ssagcn reproduce --retrain` for Table 3: the run folder already holds the SSAGCN (here a copy
    of sdd.pt), so only the two sampler stages run, on it, with their presets' settings, exported
    into the run folder, where Table 3 reads them (the shipped files untouched); the
    goal sampler as one run per seed of sdd.SDD_GOAL_SEEDS (on stitched tracks), merged into one
    ensemble (each run's heatmap a member, the SSAGCN unchanged) with the test-time settings chosen on val
    (sdd.SDD_GOAL_SAMPLER_SETTINGS). A seed whose run is already there is not trained again."""
    import ssagcn.evaluation.reproduce as reproduce
    import ssagcn.training as training
    import ssagcn.data.datasets.sdd as sdd
    from ssagcn.checkpoints import load_model, save_model
    from ssagcn.checkpoints import build_model

    def fake_stage(base, dm, cfg, out, export_path, progress):
        if cfg.eval.sampler == "purposive":
            calls.append(("sampler", (base, dm, cfg, out), {"export_path": export_path}))
            return
        calls.append(("goal", (base, dm, cfg, out), {"export_path": export_path}))
        torch.manual_seed(0)  # the same SSAGCN weights in every run, as on the frozen sdd.pt
        model = build_model(cfg)
        torch.manual_seed(100 + cfg.train.seed)
        for p in GOAL.head(model).parameters():
            p.data.normal_()
        save_model(model, cfg, export_path, {"command": f"train-sampler seed {cfg.train.seed}"})

    calls = []
    base_file = tmp_path / "runs" / "sdd" / "model.pt"
    base_file.parent.mkdir(parents=True)
    base_file.write_bytes(sdd.SDD_CHECKPOINT.read_bytes())
    shipped_goal = sdd.SDD_GOAL_CHECKPOINT.read_bytes()
    monkeypatch.setattr(training, "train", lambda *a, **k: calls.append(("base", a, k)))
    monkeypatch.setattr(training, "TrajectoryDataModule", lambda cfg, dataset: "datamodule")
    monkeypatch.setattr(training, "train_sampler", fake_stage)
    seeds = sdd.SDD_GOAL_SEEDS
    assert len(seeds) >= 2 and len(set(seeds)) == len(seeds)
    first = tmp_path / "runs" / "sdd_goal" / f"seed{seeds[0]}" / "model.pt"
    fake_stage(base_file, None, training.stage_config(load_model(base_file)[1],
              overrides=[*sdd.SDD_GOAL_TRAIN_SETTINGS, f"train.seed={seeds[0]}"], kind="goal"), first.parent, first,
              False)
    calls.clear()
    reproduce.retrain_sdd(tmp_path / "runs", progress=False)
    assert [c[0] for c in calls] == ["sampler"] + ["goal"] * (len(seeds) - 1)
    runs = [first]
    for seed, (_, (base, dm, gcfg, out), kw) in zip(seeds[1:], calls[1:]):
        assert base == base_file and out == tmp_path / "runs" / "sdd_goal" / f"seed{seed}"
        assert gcfg.eval.sampler == "goal" and gcfg.goal.grid == 24 and gcfg.goal.refine == 1
        assert gcfg.train.seed == seed and gcfg.goal.members == 1
        # the stitched training tracks of the recipe (configs/recipes/sdd_goal.yaml)
        assert (gcfg.data.sdd_train_stride, gcfg.train.batch_size, gcfg.train.epochs) == (4, 64, 10)
        runs.append(kw["export_path"])
    assert sdd.SDD_GOAL_CHECKPOINT.read_bytes() == shipped_goal
    assert reproduce.sdd_models(tmp_path / "runs")["ssagcn_goal"] == tmp_path / "runs" / "sdd_goal" / "model.pt"
    shipped, scfg, smeta = load_model(tmp_path / "runs" / "sdd_goal" / "model.pt")
    assert sdd.SDD_GOAL_SAMPLER_SETTINGS == ("goal.refine=3", "eval.point=goal", "goal.point=expected",
                                             "goal.order=across")
    assert (scfg.goal.refine, scfg.eval.point, scfg.goal.point, scfg.goal.order) == (3, "goal", "expected", "across")
    assert scfg.goal.members == len(seeds) and "merge-goal" in smeta["sampler_settings"]["source_command"]
    for member, path in zip(GOAL.head(shipped).members, runs):
        trained = load_model(path)[0]
        for k, v in GOAL.head(trained).state_dict().items():
            torch.testing.assert_close(member.state_dict()[k], v, atol=0, rtol=0)
    for k, v in trained.state_dict().items():
        if not k.startswith("sampler_heads."):
            torch.testing.assert_close(shipped.state_dict()[k], v, atol=0, rtol=0)
    (_, (base, dm, cfg, out), kw) = calls[0]
    assert base == base_file and dm == "datamodule" and out == tmp_path / "runs" / "sdd_purposive"
    assert kw["export_path"] == tmp_path / "runs" / "sdd_purposive" / "model.pt"
    assert cfg.purposive.samples == 20 and cfg.purposive.hidden == 128 and cfg.eval.sampler == "purposive"


def test_paper_cells_follow_the_chosen_splits(tmp_path):
    """With a subset of splits, each paper cell stands under its own split (zara1 is the 4th)."""
    from ssagcn.evaluation.reproduce import PAPER_TABLE4, reproduce

    reproduce(tmp_path, ["zara1"], [0], ["table4"])
    lines = (tmp_path / "table4.md").read_text().splitlines()
    linear = next(line for line in lines if line.startswith("| paper: Linear |"))
    assert linear == "| paper: Linear | 3.776 | 2.670 |" and PAPER_TABLE4["cv"].split()[3] == "3.776"


def test_paper_figures_6_to_8(tmp_path):
    """Fig. 6-8 from the shipped models, windows by the fixed rules of ssagcn.evaluation.figures."""
    import matplotlib.image as mpimg

    from ssagcn.evaluation.figures import FIG6_SIZES, first_window
    from ssagcn.evaluation.reproduce import reproduce

    res = reproduce(tmp_path, ["zara1"], [0], ["fig7"])["figures"]
    for name in ("fig6_distributions", "fig7_graph", "fig8_sdd_scene"):
        img = mpimg.imread(tmp_path / f"{name}.png")
        assert img.shape[0] > 300 and img[..., :3].std() > 0.05
    assert res["fig6"]["window"] == res["fig7"]["window"] and res["fig8"]["video"] == "coupa_0"
    from ssagcn.config import load_config
    from ssagcn.data.datasets import load_split

    ws = load_split(load_config(split="zara1").data, "test")
    w = first_window(ws, FIG6_SIZES)
    assert w == res["fig6"]["window"] and FIG6_SIZES[0] <= ws.sizes[w] <= FIG6_SIZES[1]
    assert not any(FIG6_SIZES[0] <= n <= FIG6_SIZES[1] for n in ws.sizes[:w])  # the first such window
