"""Command line: ``ssagcn train | train-sampler | merge-goal | set-sampler | evaluate | reproduce | select-cv-noise | params | predict | export | plot``."""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from .config import CONFIG_DIR, SPLITS, ConfigError, load_config


def _config_from_args(args: argparse.Namespace):
    path = args.config or CONFIG_DIR / f"{args.split}.yaml"
    layers = [CONFIG_DIR / "presets" / f"{p}.yaml" for p in args.preset]
    return load_config(path, args.set, split=args.split if args.config else None, layers=layers)


def lightning_devices(value: str) -> int | str:
    """``--devices``: a count ("4") or a Lightning keyword ("auto")."""
    return int(value) if str(value).isdigit() else value


def _add_config_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--split", default="zara1", choices=SPLITS, help="leave-one-out split")
    p.add_argument("--config", help="YAML config (default: configs/<split>.yaml)")
    p.add_argument("--preset", action="append", default=[],
                   help="overlay configs/presets/NAME.yaml (paper, public, ablation, scene, scene_last)")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE", help="override one setting")


def cmd_train(args: argparse.Namespace) -> int:
    if args.dataset == "sdd":  # Stanford Drone Dataset (issue #5)
        from .sdd import cli_train

        return cli_train(args)
    from .training import train

    cfg = _config_from_args(args)
    out = Path(args.out or f"runs/{cfg.data.split}")
    r = train(cfg, out, accelerator=args.accelerator, devices=lightning_devices(args.devices), strategy=args.strategy,
              resume=not args.no_resume, progress=not args.no_progress, export_path=args.export)
    print(json.dumps({k: v for k, v in r.items() if k != "trainer"}, indent=2))
    return 0


def cmd_train_sampler(args: argparse.Namespace) -> int:
    from .checkpoints import load_model
    from .goal import train_goal
    from .purposive import stage_config, train_purposive

    _, base_cfg, _ = load_model(args.checkpoint)
    cfg = stage_config(base_cfg, args.samples, args.set, kind=args.kind)
    if args.dataset == "sdd":
        from .sdd import sdd_datamodule

        dm = sdd_datamodule(cfg)
    else:
        from .training import TrajectoryDataModule

        dm = TrajectoryDataModule(cfg)
    out = Path(args.out or f"runs/{args.kind}_{cfg.data.split}")
    stage = train_goal if args.kind == "goal" else train_purposive
    r = stage(args.checkpoint, dm, cfg, out, export_path=args.export, progress=not args.no_progress,
              accelerator=args.accelerator, devices=lightning_devices(args.devices))
    print(json.dumps(r, indent=2))
    return 0


def cmd_merge_goal(args: argparse.Namespace) -> int:
    from .checkpoints import save_model
    from .goal import merge_command, merge_goal_models

    paths = [p for p in args.checkpoint.split(",") if p]
    model, cfg, meta = merge_goal_models(paths)
    meta["command"] = merge_command(paths, args.export)
    save_model(model, cfg, args.export, meta)
    print(json.dumps({"model": args.export, "goal_members": cfg.model.goal_members,
                      "merged_from": meta["merged_from"]}, indent=2))
    return 0


def cmd_set_sampler(args: argparse.Namespace) -> int:
    import shlex

    from .checkpoints import save_model, with_sampler_settings

    model, cfg, meta = with_sampler_settings(args.checkpoint, args.set)
    sets = " ".join(f"--set {shlex.quote(s)}" for s in args.set)
    meta["command"] = f"ssagcn set-sampler --checkpoint {shlex.quote(args.checkpoint)} {sets} --export {shlex.quote(args.export)}"
    save_model(model, cfg, args.export, meta)
    print(json.dumps({"model": args.export, "set": meta["sampler_settings"]["set"]}, indent=2))
    return 0


def cmd_params(args: argparse.Namespace) -> int:
    from .encoders import ENCODERS
    from .model import SSAGCN, count_parameters, scene_parameters

    cfg = _config_from_args(args)
    model = SSAGCN(cfg.model, cfg.graph)
    n, n_scene = count_parameters(model), scene_parameters(model)
    print(f"SSAGCN parameters: {n:,} (scene_dim={cfg.model.scene_dim}, tcn_node_kernel={cfg.model.tcn_node_kernel})")
    if model.scene_att is not None:
        spec = ENCODERS[cfg.model.scene_encoder]
        print(f"  without the scene part: {n - n_scene:,}; scene part ({cfg.model.scene}, {cfg.model.scene_encoder}): "
              f"{n_scene:,} (attention Eq. 8 {count_parameters(model.scene_att):,}, phi's scene columns {n_scene - count_parameters(model.scene_att):,})")
        if spec.frozen:
            backbone = sum(p.numel() for p in spec.network(cfg.model).parameters())
            print(f"  frozen {cfg.model.scene_encoder} backbone, not trained (features cached per scene): {backbone:,}")
    print("paper: 7,578 without scene; Social-STGCNN: 7,563")
    return 0


def cmd_select_cv_noise(args: argparse.Namespace) -> int:
    if args.dataset == "sdd":  # Stanford Drone Dataset (issue #5)
        from .sdd import cli_select_cv_noise

        return cli_select_cv_noise(args)
    from .benchmark import select_cv_noise
    from .data import load_split

    out = Path(args.output or "results/eth_ucy_cv_noise.json")
    result = json.loads(out.read_text()) if out.is_file() else {}
    for split in args.splits:
        cfg = load_config(CONFIG_DIR / f"{split}.yaml")
        r = select_cv_noise(load_split(cfg.data, "val"), cfg.data.obs_len, cfg.data.pred_len)
        result[split] = r
        print(split, "per-agent:", r["per_agent"], "joint:", r["joint"])
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=1))
    return 0


def cmd_evaluate(args: argparse.Namespace) -> int:
    if args.dataset == "sdd":  # Stanford Drone Dataset (issue #5)
        from .sdd import cli_evaluate

        return cli_evaluate(args)
    from .benchmark import evaluate_benchmark, markdown_table, write_results

    models = None
    if args.checkpoint:
        if len(args.splits) != 1 and "{split}" not in args.checkpoint:
            raise ConfigError("with several splits, --checkpoint must contain '{split}'")
        models = {args.name: args.checkpoint}
    results = evaluate_benchmark(
        args.splits, args.checkpoint_dir, args.seeds, args.phase, args.samples, args.sampler, models=models
    )
    results["command"] = "ssagcn " + " ".join(sys.argv[1:])
    table = markdown_table(results)
    print(table)
    if args.output:
        write_results(args.output, results, table, f"Generated by `{results['command']}` ({args.phase} split, seeds {args.seeds}).")
    if args.save_predictions:
        _save_predictions(args)
    return 0


def _save_predictions(args: argparse.Namespace) -> None:
    from .benchmark import CHECKPOINT_DIR
    from .checkpoints import load_model
    from .data import load_split
    from .evaluation import evaluate, save_predictions
    from .predictors import ModelPredictor
    from .scene import scene_bank

    for split in args.splits:
        ckpt = (args.checkpoint or str(Path(args.checkpoint_dir or CHECKPOINT_DIR) / "{split}.pt")).format(split=split)
        model, cfg, _ = load_model(ckpt)
        ws = load_split(cfg.data, args.phase)
        sampler = args.sampler or cfg.eval.sampler
        scenes = scene_bank(ws.files, cfg.model, cfg.data.scene_root)
        metrics, preds = evaluate(ModelPredictor(model), ws, cfg.data.obs_len, args.samples, sampler, args.seeds[0],
                                  keep_predictions=True, scenes=scenes)
        path = args.save_predictions if len(args.splits) == 1 else args.save_predictions.replace(".npz", f"_{split}.npz")
        meta = {"split": split, "phase": args.phase, "checkpoint": ckpt, "sampler": sampler, "seed": args.seeds[0],
                "samples": args.samples, "metrics": metrics}
        save_predictions(path, ws, cfg.data.obs_len, preds, meta)
        print(f"predictions written to {path}")


def cmd_predict(args: argparse.Namespace) -> int:
    from .predict import Predictor

    pred = Predictor.from_checkpoint(args.checkpoint) if args.checkpoint else Predictor.from_pretrained(args.pretrained)
    scene = None
    if args.scene:
        from .scene import Scene

        scene = Scene.from_folder(args.scene)
    suffix = Path(args.output).suffix.lower()
    if suffix not in (".csv", ".json"):
        raise ValueError(f"--output must end in .csv or .json, got {args.output!r}")
    fc = pred.predict(args.input, samples=args.samples, sampler=args.sampler, seed=args.seed,
                      frame_step=args.frame_step, fps=args.fps, fill_gaps=args.fill_gaps, scene=scene)
    (fc.to_csv if suffix == ".csv" else fc.to_json)(args.output)
    print(fc.summary())
    print(f"written to {args.output}")
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    from .checkpoints import load_model
    from .export import export_model

    model, _, _ = load_model(args.checkpoint)
    path = export_model(model, args.output, args.format, args.adjacency)
    t = model.cfg.obs_len
    inputs = f"obs (B, {t}, N, 2), mask (B, N)" + (f", adj (B, {t}, N, N)" if args.adjacency == "input" else "")
    print(f"{args.format} model written to {path}: inputs {inputs}; outputs mu (world positions), sigma, rho")
    return 0


def cmd_plot_predictions(args: argparse.Namespace) -> int:
    from .plots import plot_predictions

    path = plot_predictions(args.predictions, args.window, args.output, args.scene_image, args.homography)
    print(f"written to {path}")
    return 0


def cmd_plot_graph(args: argparse.Namespace) -> int:
    from .plots import load_window, plot_graph

    if args.predictions:
        obs, name = load_window(args.predictions, args.window)["obs"], f"{Path(args.predictions).name} window {args.window}"
    else:
        from .data import load_split

        data_cfg = load_config(split=args.split).data
        ws = load_split(data_cfg, args.phase)
        if not 0 <= args.window < len(ws):
            raise ValueError(f"window {args.window} out of range: {args.split}/{args.phase} has windows 0..{len(ws) - 1}")
        obs, name = ws.tracks(args.window)[:, : data_cfg.obs_len], f"{args.split}/{args.phase} window {args.window}"
    path = plot_graph(obs, args.step, args.output, title=name)
    print(f"written to {path}")
    return 0


def cmd_plot_curves(args: argparse.Namespace) -> int:
    from .plots import plot_curves

    path = plot_curves(args.run, args.output)
    print(f"written to {path}")
    return 0


def cmd_reproduce(args: argparse.Namespace) -> int:
    from .reproduce import TABLES, plan, reproduce, retrain, retrain_sdd

    tables = args.only or list(TABLES)
    if args.retrain and "table3" in tables:
        retrain_sdd(Path(args.run_dir), progress=not args.no_progress)
    if args.retrain:
        names = args.variants or sorted({n for t in tables for n in TABLES[t]})
        todo = plan(names, args.splits, force=args.force)
        if todo:
            retrain(todo, Path(args.run_dir), progress=not args.no_progress)
        else:
            print("all checkpoints present; nothing to retrain (--force retrains)")
    reproduce(Path(args.output), args.splits, args.seeds, tables)
    return 0


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="ssagcn", description="SSAGCN pedestrian trajectory prediction")
    sub = ap.add_subparsers(dest="command", required=True)

    p = sub.add_parser("train", help="train on one split (resumes from OUT/checkpoints/last.ckpt)")
    _add_config_args(p)
    p.add_argument("--out", help="run folder (default runs/<split>)")
    p.add_argument("--export", help="where to write the val-selected model file (default OUT/model.pt)")
    p.add_argument("--accelerator", default="cpu", help="Lightning accelerator: cpu, gpu, auto ...")
    p.add_argument("--devices", default="1", help="Lightning devices (a count or 'auto')")
    p.add_argument("--strategy", default="auto", help="Lightning strategy, e.g. ddp")
    p.add_argument("--no-resume", action="store_true", help="start afresh even if last.ckpt exists")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--dataset", default="eth_ucy", choices=("eth_ucy", "sdd"), help="sdd: Stanford Drone Dataset (ssagcn.sdd)")
    p.set_defaults(func=cmd_train)

    p = sub.add_parser("train-sampler", help="train a learned sampler (purposive: NPSN-style; goal: scene-aware "
                                             "heatmap) for a trained model (frozen)")
    p.add_argument("--checkpoint", required=True, help="the trained model (its config gives data and model settings)")
    p.add_argument("--kind", default="purposive", choices=("purposive", "goal"),
                   help="purposive: K points from observed motion (ssagcn.purposive); goal: a heatmap read with "
                        "the walkable mask, reduced to K by k-means (ssagcn.goal)")
    p.add_argument("--samples", type=int, default=20,
                   help="K: the points a purposive sampler learns; a goal sampler's default K")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="override one setting of the stage (configs/presets/<kind>.yaml: lr, epochs ...)")
    p.add_argument("--out", help="run folder (default runs/<kind>_<split>)")
    p.add_argument("--export", help="where to write the model with its sampler (default OUT/model.pt)")
    p.add_argument("--accelerator", default="cpu", help="Lightning accelerator: cpu, gpu, auto ...")
    p.add_argument("--devices", default="1", help="Lightning devices (a count or 'auto')")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--dataset", default="eth_ucy", choices=("eth_ucy", "sdd"), help="sdd: Stanford Drone Dataset")
    p.set_defaults(func=cmd_train_sampler)

    p = sub.add_parser("merge-goal", help="join the goal heatmaps of several runs on one model into one ensemble")
    p.add_argument("--checkpoint", required=True,
                   help="comma-separated goal-sampler models trained on the same base checkpoint")
    p.add_argument("--export", required=True, help="where to write the merged model")
    p.set_defaults(func=cmd_merge_goal)

    p = sub.add_parser("set-sampler", help="change a trained model's test-time sampler settings (weights unchanged)")
    p.add_argument("--checkpoint", required=True, help="the model file")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="one of model.goal_temperature, model.goal_refine, eval.sampler, eval.samples (repeatable)")
    p.add_argument("--export", required=True, help="where to write the model (may be the same file)")
    p.set_defaults(func=cmd_set_sampler)

    p = sub.add_parser("evaluate", help="ADE/FDE at K=1 and best-of-K (per-agent and joint) over seeds")
    p.add_argument("--splits", nargs="+", default=list(SPLITS), choices=SPLITS)
    p.add_argument("--checkpoint-dir", default=None, help="folder with <split>.pt (default: shipped checkpoints/)")
    p.add_argument("--checkpoint", help="one model file (use {split} in the name for several splits)")
    p.add_argument("--name", default="ssagcn", help="row label for --checkpoint")
    p.add_argument("--phase", default="test", choices=("train", "val", "test"))
    p.add_argument("--samples", type=int, default=20)
    p.add_argument("--sampler", default=None, help="independent | shared | sobol | halton (default: the model's config)")
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    p.add_argument("--output", help="results JSON (a .md table is written beside it)")
    p.add_argument("--save-predictions", help="FILE.npz with every observed track, future, mean and sample")
    p.add_argument("--dataset", default="eth_ucy", choices=("eth_ucy", "sdd"), help="sdd: Stanford Drone Dataset (ssagcn.sdd)")
    p.set_defaults(func=cmd_evaluate)

    p = sub.add_parser("select-cv-noise", help="choose the sampled constant-velocity noise on val")
    p.add_argument("--splits", nargs="+", default=list(SPLITS), choices=SPLITS)
    p.add_argument("--output", help="results JSON (default results/<dataset>_cv_noise.json; the shipped choice is ssagcn/assets/baselines/)")
    p.add_argument("--dataset", default="eth_ucy", choices=("eth_ucy", "sdd"), help="sdd: Stanford Drone Dataset (ssagcn.sdd)")
    p.set_defaults(func=cmd_select_cv_noise)

    p = sub.add_parser("reproduce", help="the paper's Tables 1, 3 (SDD), 4, 5, 6, 7 and Fig. 5 from the shipped checkpoints")
    p.add_argument("--retrain", action="store_true", help="train missing checkpoints first (resumable)")
    p.add_argument("--force", action="store_true", help="with --retrain: retrain even if checkpoints exist")
    p.add_argument("--variants", nargs="+", help="with --retrain: only these variants (see ssagcn.reproduce.VARIANTS)")
    p.add_argument("--only", nargs="+", choices=["table1", "table3", "table4", "table5", "table6", "fig5", "table7"])
    p.add_argument("--splits", nargs="+", default=list(SPLITS), choices=SPLITS)
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    p.add_argument("--output", default="results/reproduce")
    p.add_argument("--run-dir", default="runs/reproduce")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=cmd_reproduce)

    p = sub.add_parser("params", help="print the parameter count of a config's model")
    _add_config_args(p)
    p.set_defaults(func=cmd_params)

    p = sub.add_parser("predict", help="forecast every pedestrian of a tracks file at its last frame")
    p.add_argument("--input", required=True, help="tracks: .txt (frame ped x y) or .csv (frame,ped,x,y; header optional)")
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--checkpoint", help="model file")
    src.add_argument("--pretrained", choices=SPLITS, help="shipped model checkpoints/<NAME>.pt")
    p.add_argument("--samples", type=int, default=20, help="samples per pedestrian (0: none)")
    p.add_argument("--output", required=True, help="out.csv (one row per pedestrian and step) or out.json")
    p.add_argument("--fps", type=float, default=None, help="frame numbers per second (default: one frame step = 0.4 s)")
    p.add_argument("--frame-step", type=float, default=None, help="frame increment per observation (default: inferred)")
    p.add_argument("--sampler", default=None, help="default: the model's configured sampler")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--fill-gaps", action="store_true", help="interpolate interior gaps of at most 2 steps")
    p.add_argument("--scene", default=None,
                   help="scene folder (walkable mask, homography; see ssagcn.scene.Scene.from_folder), read by the "
                        "goal sampler")
    p.set_defaults(func=cmd_predict)

    p = sub.add_parser("export", help="export a model to TorchScript or ONNX (mu in world positions)")
    p.add_argument("--checkpoint", required=True)
    p.add_argument("--format", required=True, choices=("torchscript", "onnx"))
    p.add_argument("--output", required=True)
    p.add_argument("--adjacency", default="inside", choices=("inside", "input"),
                   help="build the graph inside the exported model, or take it as a third input")
    p.set_defaults(func=cmd_export)

    p = sub.add_parser("plot", help="PNG figures: predictions, social graph, training curves")
    plot_sub = p.add_subparsers(dest="plot_command", required=True)
    q = plot_sub.add_parser("predictions", help="one window of an `evaluate --save-predictions` file")
    q.add_argument("--predictions", required=True, help="FILE.npz from ssagcn evaluate --save-predictions")
    q.add_argument("--window", type=int, default=0)
    q.add_argument("--scene-image", help="scene image (PNG) to draw on, in pixel coordinates")
    q.add_argument("--homography", help="H.txt mapping pixel [u, v, 1] to world")
    q.add_argument("--output", required=True, help="PNG file")
    q.set_defaults(func=cmd_plot_predictions)
    q = plot_sub.add_parser("graph", help="adjacency of one observed step: social soft attention vs Social-STGCNN")
    q.add_argument("--predictions", help="take the window from this predictions .npz (default: a shipped split)")
    q.add_argument("--split", default="zara1", choices=SPLITS)
    q.add_argument("--phase", default="test", choices=("train", "val", "test"))
    q.add_argument("--window", type=int, default=0)
    q.add_argument("--step", type=int, default=-1, help="observed step, 0-based (default: the last)")
    q.add_argument("--output", required=True, help="PNG file")
    q.set_defaults(func=cmd_plot_graph)
    q = plot_sub.add_parser("curves", help="training curves from RUN/logs/metrics.csv")
    q.add_argument("--run", required=True, help="run folder (or a metrics.csv)")
    q.add_argument("--output", required=True, help="PNG file")
    q.set_defaults(func=cmd_plot_curves)
    return ap


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if "OMP_NUM_THREADS" not in os.environ:
        import torch

        torch.set_num_threads(1)
    from .checkpoints import CheckpointError
    from .data import ChecksumError
    from .encoders import EncoderError
    from .scene import SceneError

    try:
        return args.func(args)
    except (ValueError, CheckpointError, ChecksumError, FileNotFoundError, SceneError, EncoderError) as err:
        # bad input (ValueError covers ConfigError and DataFormatError): a message, not a traceback;
        # SSAGCN_DEBUG=1 shows the traceback
        if os.environ.get("SSAGCN_DEBUG"):
            raise
        print(f"ssagcn: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
