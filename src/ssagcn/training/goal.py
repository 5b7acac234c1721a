"""Scene-aware goal sampling for a trained SSAGCN. Not part of the SSAGCN paper: an optional second
training stage (like :mod:`ssagcn.training.purposive`), reported beside the paper's random sampling.

The Gaussians stay those of the frozen model. Per agent, a G x G grid of cells covers the
heading-frame noise z of its final Gaussian in [-box, box]^2 (``goal.box``); cell q stands for the final
position ``mean_end + F z_q``. A small network (:class:`ssagcn.sampling.goal.GoalHeatmap`) gives a logit per
cell from the cell's z, the walkable mask at its world point (read through the scene's homography;
with ``goal.classes`` also those semantic classes' fractions, ``Scene.classes``) and the
agent's observed motion and Gaussian (:func:`ssagcn.sampling.purposive.purposive_features`); it is trained
with the cross-entropy of the cell of the true endpoint (z clamped to the box), as Y-Net's goal
heatmaps are (Mangalam et al., ICCV 2021), or with ``goal.label_sigma`` > 0 of a Gaussian
soft label around it (:func:`goal_target`), or with ``goal.teacher`` of another goal model's heatmap
over the same cells (:func:`teacher_target`: distillation, e.g. of a wide ensemble into one narrow,
fast network; Hinton et al., 2015). At test time the heatmap, sharpened by
``goal.temperature`` and interpolated ``goal.refine`` times finer (both chosen on val, set on a
trained file with ``ssagcn set-sampler``), is reduced to K goals by weighted k-means
(:func:`ssagcn.sampling.goal.weighted_kmeans`, deterministic), the counterpart of Y-Net's test-time
sampling trick; sample k is then the same heading-frame quantile z_k of every step's Gaussian.
The epoch is chosen on val best-of-K FDE. With ``goal.members`` > 1 several heatmaps are
trained side by side, each on its own cross-entropy, and averaged (a deep ensemble).

The stage does not rotate its batches (the heatmap's inputs are in the heading frame, so a rotation
would change nothing); with ``goal.augment_mirror`` it reflects half of them, a new chirality of
the same scene, with the mask still read at the true points (:func:`mirror_batch`); with
``goal.augment_reverse`` it plays half of them backwards in time (:func:`reverse_batch`), new
start-goal pairs on the same paths.
With ``goal.slots`` the network also learns to place the goals itself, on the k-means objective of
the (teacher's) refined heatmap (:func:`placement_distortion`).
:func:`merge_goal_models` joins the heatmaps of several such runs on one SSAGCN into one larger
ensemble (``ssagcn merge-goal``).
"""

from __future__ import annotations

import dataclasses
import shlex
from pathlib import Path
from typing import Any

import torch
import torch.nn.functional as F

from ssagcn.checkpoints import build_model, load_model
from ssagcn.config import Config, GraphConfig, display_path
from ssagcn.data.batches import Batch
from ssagcn.data.datasets import dataset_of
from ssagcn.models.graph import adjacency
from ssagcn.models.ssagcn import SSAGCN
from ssagcn.sampling import sample_positions
from ssagcn.training.stages import SamplerStageModule, register_stage
from ssagcn.sampling import GOAL, GoalEnsemble, GoalHeatmap, final_factor
from ssagcn.sampling.bridge import fit_goal_bridge
from ssagcn.sampling.goal import goal_inputs, refine_heatmap


def endpoint_noise(model: SSAGCN, M: torch.Tensor, obs: torch.Tensor, heading: torch.Tensor,
                   future: torch.Tensor) -> torch.Tensor:
    """The heading-frame noise z (B, N, 2) of the true endpoint under the final Gaussian:
    ``z = F^-1 (future[:, -1] - obs[:, -1] - heading)``."""
    return torch.linalg.solve(final_factor(model, M), (future[:, -1] - obs[:, -1] - heading).unsqueeze(-1)).squeeze(-1)


def goal_cell(model: SSAGCN, M: torch.Tensor, obs: torch.Tensor, heading: torch.Tensor,
              future: torch.Tensor) -> torch.Tensor:
    """The grid cell (B, N) of ``model``'s goal heatmap nearest to the true endpoint's noise z
    (:func:`endpoint_noise`), which is clamped to the box."""
    z = endpoint_noise(model, M, obs, heading, future)
    head = GOAL.head(model)
    G, box = head.grid, head.box
    ij = ((z.clamp(-box, box) + box) / (2 * box) * (G - 1)).round().long()
    return ij[..., 0] * G + ij[..., 1]


def goal_target(model: SSAGCN, M: torch.Tensor, obs: torch.Tensor, heading: torch.Tensor,
                future: torch.Tensor) -> torch.Tensor:
    """The heatmap's soft label (B, N, Q) for ``goal.label_sigma`` = s > 0: a Gaussian of s cells'
    width around the true endpoint's noise z (clamped to the box) evaluated at the cells and
    normalised, ``p_q ~ exp(-|z - z_q|^2 / (2 (s h)^2))`` with h the cell spacing."""
    head = GOAL.head(model)
    z = endpoint_noise(model, M, obs, heading, future).clamp(-head.box, head.box)
    h = 2 * head.box / (head.grid - 1)
    d2 = ((z[..., None, :] - head.z) ** 2).sum(-1)  # (B, N, Q)
    return torch.softmax(-d2 / (2 * (head.cfg.label_sigma * h) ** 2), -1)


#: the settings a ``goal.teacher`` must share with the stage, so that its heatmap covers the same
#: box and reads the same scene channels (its grid may differ: :func:`teacher_target`)
TEACHER_KEYS = ("box", "classes", "path", "map_size")


def ssagcn_state(model: SSAGCN) -> dict[str, torch.Tensor]:
    """``model``'s weights without its learned samplers' heads."""
    return {k: v for k, v in model.state_dict().items() if not k.startswith("sampler_heads.")}


def load_teacher(cfg: Config) -> SSAGCN:
    """The frozen model of ``cfg.goal.teacher`` (a file or zoo name); ValueError unless it has a
    goal sampler over the same box and scene inputs (:data:`TEACHER_KEYS`; its grid may differ) on
    an SSAGCN of the same settings (its weights are compared with the base model's when the stage
    starts)."""
    name = cfg.goal.teacher
    teacher, tcfg, _ = load_model(name)
    if GOAL.section not in teacher.sampler_heads:
        raise ValueError(f"goal.teacher={name}: has no goal sampler to distil; name a model trained with "
                         "`ssagcn train-sampler --kind goal`")
    diff = [f"goal.{k}" for k in TEACHER_KEYS if getattr(tcfg.goal, k) != getattr(cfg.goal, k)]
    diff += [sec for sec in ("model", "graph") if getattr(tcfg, sec) != getattr(cfg, sec)]
    if diff:
        raise ValueError(f"goal.teacher={name}: its {', '.join(diff)} settings differ from the stage's; distil a "
                         "teacher trained on the same base model with the same cells")
    for p in teacher.parameters():
        p.requires_grad_(False)
    return teacher.eval()


def teacher_target(teacher: SSAGCN, features: torch.Tensor, maps: torch.Tensor, grid: int) -> torch.Tensor:
    """The heatmap's target (A, grid * grid) with ``goal.teacher``: the teacher's probabilities over
    its cells (an ensemble's mean probability; temperature 1, unrefined) from the agents' ``features``
    (1, A, F) and the scene channels at the teacher's cells ``maps`` (1, A, C, Q) of
    :func:`ssagcn.sampling.goal.goal_inputs` (the student's own where the grids agree:
    :func:`load_teacher` checks the rest). A teacher of another grid over the same box is read at the
    student's ``grid`` x ``grid`` cell centres: its log-probabilities interpolated bilinearly
    between its cell centres (the corner cells coincide), renormalised."""
    with torch.no_grad():
        logp = GOAL.head(teacher)(features, maps)[0]
        own = GOAL.head(teacher).grid
        if own != grid:
            logp = F.interpolate(torch.log_softmax(logp, -1).reshape(-1, 1, own, own), size=(grid, grid),
                                 mode="bilinear", align_corners=True).reshape(len(logp), grid * grid)
        return torch.softmax(logp, -1)


def placement_distortion(p: torch.Tensor, points: torch.Tensor, z: torch.Tensor, slot_logits: torch.Tensor,
                         refine: int) -> torch.Tensor:
    """The training loss of the learned goals (``goal.slots``): the weighted k-means objective of
    the goals of ``slot_logits`` (A, S, Q) on the heatmap ``p`` (A, Q) (the teacher's, or the
    network's own, detached) refined ``refine`` times, i.e. the expected squared world distance
    from a cell of the refined heatmap to its nearest goal, over the heatmap's own variance
    (scale free: 1 for one goal at the mean, 0 for goals on every cell), averaged over the agents.
    This is what :func:`ssagcn.sampling.goal.weighted_kmeans` lowers by Lloyd iterations."""
    fine_p, fine_points, _ = refine_heatmap(torch.log(p.clamp_min(1e-30)), points, z, refine)
    goals = torch.softmax(slot_logits, -1) @ points  # (A, S, 2) world
    nearest = ((fine_points[:, :, None] - goals[:, None]) ** 2).sum(-1).min(-1).values  # (A, Q')
    mean = (fine_p[..., None] * fine_points).sum(1, keepdim=True)
    variance = (fine_p * ((fine_points - mean) ** 2).sum(-1)).sum(-1)
    return ((fine_p * nearest).sum(-1) / variance.clamp_min(1e-12)).mean()


def reverse_batch(batch: Batch, obs_len: int, graph_cfg: GraphConfig) -> Batch:
    """``batch`` played backwards in time: every window's agents walk their steps from the last
    to the first, so the first ``obs_len`` steps observed are the original last ones and the
    endpoint is the original start. Every agent of a window is present at all of its steps, so
    the reversed windows are valid windows of the same scene; their adjacency is recomputed from
    the reversed observed steps (:func:`ssagcn.models.graph.adjacency`) and the scene inputs carry the
    reversed observed positions."""
    traj = batch.traj.flip(1)
    obs = traj[:, :obs_len]
    adj = None if batch.adj is None else adjacency(obs.double(), batch.mask, graph_cfg).to(batch.adj.dtype)
    scene = None if batch.scene is None else dataclasses.replace(batch.scene, positions=obs.clone())
    return dataclasses.replace(batch, traj=traj, adj=adj, scene=scene)


def mirror_batch(batch: Batch) -> Batch:
    """``batch`` reflected in the world x axis (y -> -y), with its scenes' world-to-grid maps
    composed with the same reflection, so that the walkable mask is read where the unreflected point
    lies. The social soft attention adjacency only uses distances and dot products, which the
    reflection keeps, so the cached graphs stay valid."""
    flip = batch.traj.new_tensor([1.0, -1.0])
    scene = batch.scene
    if scene is not None:
        reflect = torch.diag(scene.world_to_grid.new_tensor([1.0, -1.0, 1.0]))
        scene = dataclasses.replace(scene, world_to_grid=scene.world_to_grid @ reflect,
                                    positions=scene.positions * flip)
    return dataclasses.replace(batch, traj=batch.traj * flip, scene=scene)


@register_stage
class GoalModule(SamplerStageModule):
    """Trains the :class:`~ssagcn.sampling.goal.GoalHeatmap` (or
    :class:`~ssagcn.sampling.goal.GoalEnsemble`) of ``model``; the rest of the SSAGCN is frozen
    (loaded from the base checkpoint by :func:`ssagcn.training.train_sampler`)."""

    SAMPLER = GOAL

    def __init__(self, config: dict[str, Any]):
        super().__init__(config)
        self.teacher = load_teacher(self.cfg) if self.cfg.goal.teacher else None

    def on_fit_start(self) -> None:
        if self.cfg.goal.bridge == "conditional":  # the frozen SSAGCN's, so fitted once before the heatmap trains
            dm = self.trainer.datamodule
            ws, scenes = ((dm.train_ws, dm.train_scenes) if hasattr(dm, "train_ws")  # a TrajectoryDataModule
                          else dataset_of(self.cfg.data).fit_windows(self.cfg))
            fit_goal_bridge(self.model, ws, self.cfg.data.obs_len, scenes)
        if self.teacher is None:
            return
        mine, theirs = ssagcn_state(self.model), ssagcn_state(self.teacher)
        if any(not torch.equal(v, theirs[k].to(v.device)) for k, v in mine.items()):
            raise ValueError(f"goal.teacher={self.cfg.goal.teacher}: its SSAGCN weights differ from the base model's; "
                             "distil a teacher trained on this base model")

    def on_train_epoch_start(self) -> None:
        super().on_train_epoch_start()
        if self.teacher is not None:
            self.teacher.eval()

    def training_step(self, batch: Batch, batch_idx: int) -> torch.Tensor:
        T = self.cfg.data.obs_len
        if self.cfg.goal.augment_mirror and torch.rand(()) < 0.5:
            batch = mirror_batch(batch)
        if self.cfg.goal.augment_reverse and torch.rand(()) < 0.5:
            batch = reverse_batch(batch, T, self.cfg.graph)
        obs, future = batch.traj[:, :T], batch.traj[:, T:]
        with torch.no_grad():
            g = self.model(obs, batch.mask, batch.adj, batch.scene)
            heading = self.model.to_positions(obs, g.mu)[:, -1] - obs[:, -1]
        features, maps, M, points = goal_inputs(self.model, obs, g, heading, batch.scene, batch.mask)
        if self.cfg.goal.slots:  # one network: its heatmap (1, A, Q) and its placement maps (1, A, S, Q)
            logits, slot_logits = self.head.forward_all(features, maps)
        else:
            logits, slot_logits = self.head.member_logits(features, maps)[:, 0], None  # (E, A, Q), the real agents
        if self.teacher is not None:  # the teacher reads the mask at its own cells where its grid differs
            tmaps = (maps if GOAL.head(self.teacher).grid == self.cfg.goal.grid
                     else goal_inputs(self.teacher, obs, g, heading, batch.scene, batch.mask)[1])
            target = teacher_target(self.teacher, features, tmaps, self.cfg.goal.grid)
        else:
            label = goal_target if self.cfg.goal.label_sigma > 0 else goal_cell
            target = label(self.model, M, obs, heading, future)[batch.mask]
        loss = torch.stack([F.cross_entropy(member, target) for member in logits]).mean()
        if slot_logits is not None:
            p = target if self.teacher is not None else torch.softmax(logits[0], -1).detach()
            distortion = placement_distortion(p, points, self.head.z, slot_logits[0], self.cfg.goal.refine)
            self.log("train/distortion", distortion, prog_bar=True, batch_size=batch.traj.shape[0])
            loss = loss + distortion
        self.log("train/loss", loss, prog_bar=True, batch_size=batch.traj.shape[0])
        return loss

    def val_samples(self, batch: Batch) -> torch.Tensor:
        obs = batch.traj[:, : self.cfg.data.obs_len]
        g = self.model(obs, batch.mask, batch.adj, batch.scene)
        mean = self.model.to_positions(obs, g.mu)
        return sample_positions(self.model, obs, g, mean, self.cfg.eval.samples, GOAL.name, torch.Generator(),
                                batch.scene, batch.mask)


def goal_members(model: SSAGCN) -> list[GoalHeatmap]:
    """The heatmap networks of ``model``'s goal sampler (one, or the members of an ensemble)."""
    head = GOAL.head(model)
    return list(head.members) if isinstance(head, GoalEnsemble) else [head]


def merge_command(paths: list[str | Path], export: str | Path) -> str:
    """The ``ssagcn merge-goal`` command line that joins ``paths`` into ``export`` (for the meta)."""
    joined = ",".join(str(p) for p in paths)
    return f"ssagcn merge-goal --checkpoint {shlex.quote(joined)} --export {shlex.quote(str(export))}"


def merge_goal_models(paths: list[str | Path]) -> tuple[SSAGCN, Config, dict[str, Any]]:
    """One model whose goal sampler is the ensemble of every heatmap in ``paths`` (mean probability,
    as :class:`~ssagcn.sampling.goal.GoalEnsemble`). The files must be goal-sampler runs on the same SSAGCN
    (equal weights) with equal settings apart from ``goal.members`` and the stage's training seed,
    which must differ between runs (the first member of two runs with one seed is a near copy); the
    first file gives the config. Raises ValueError naming the file that does not fit."""
    if len(paths) < 2:
        raise ValueError("merge-goal needs at least two goal-sampler checkpoints")
    loaded = [load_model(p) for p in paths]
    base_model, base_cfg, base_meta = loaded[0]

    def settings(cfg: Config) -> dict[str, Any]:
        d = cfg.to_dict()
        d["goal"].pop("members")
        d["train"].pop("seed")
        return d

    base_settings, base_state = settings(base_cfg), ssagcn_state(base_model)
    members: list[GoalHeatmap] = []
    sources = []
    for path, (model, cfg, meta) in zip(paths, loaded):
        if GOAL.section not in model.sampler_heads:
            raise ValueError(f"{path}: has no goal sampler (train one with `ssagcn train-sampler --kind goal`)")
        if cfg.goal.bridge != "quantile":
            raise ValueError(f"{path}: has goal.bridge={cfg.goal.bridge}; merge files with goal.bridge=quantile, then "
                             "fit the bridge of the merged file (ssagcn set-sampler --set goal.bridge=conditional)")
        if cfg.goal.slots:
            raise ValueError(f"{path}: its network places its own goals (goal.slots={cfg.goal.slots}), which an "
                             "ensemble cannot average; merge heatmaps without learned placement")
        own = settings(cfg)
        if own != base_settings:
            diff = sorted(f"{sec}.{k}" for sec, d in own.items() for k, v in d.items() if base_settings[sec].get(k) != v)
            raise ValueError(f"{path}: its settings differ from {paths[0]}'s ({', '.join(diff[:5])})")
        state = ssagcn_state(model)
        if any(not torch.equal(state[k], base_state[k]) for k in base_state):
            raise ValueError(f"{path}: its SSAGCN weights differ from {paths[0]}'s; merge heatmaps trained on "
                             "the same base model only")
        members += goal_members(model)
        sources.append({"checkpoint": display_path(path), "members": len(goal_members(model)),
                        "seed": cfg.train.seed, "best_epoch": meta.get("best_epoch"),
                        "best_score": meta.get("best_score")})
    seeds = [s["seed"] for s in sources]
    if len(set(seeds)) < len(seeds):
        raise ValueError(f"the runs share a training seed ({seeds}): their first heatmaps start from the same "
                         "weights and see the same batches, so they are near copies; merge runs of different seeds")
    cfg = dataclasses.replace(base_cfg, goal=dataclasses.replace(base_cfg.goal, members=len(members)))
    merged = build_model(cfg)
    merged.load_state_dict(base_state, strict=False)
    for dst, src in zip(goal_members(merged), members):
        dst.load_state_dict(src.state_dict())
    meta = {k: v for k, v in base_meta.items() if k.startswith("base_") or k in ("fit", "select")}
    meta.update({"merged_from": sources, "best_epoch": ", ".join(str(s["best_epoch"]) for s in sources),
                 "parameters": sum(p.numel() for n, p in merged.named_parameters() if not n.startswith("sampler_heads.")),
                 "sampler_parameters": sum(p.numel() for p in GOAL.head(merged).parameters())})
    return merged.eval(), cfg, meta
