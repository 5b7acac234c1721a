"""Scene-aware goal sampler (ssagcn.training.goal): weighted k-means and grid cells by hand, the mask lookup
through the homography, the untrained heatmap's centre, errors, a tiny end-to-end stage (base
weights frozen, deterministic evaluation equal to the val score), and the prediction API and
streaming with a scene."""

import dataclasses
import math

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

import ssagcn.sampling.goal

from ssagcn.checkpoints import build_model, load_model, save_model
from ssagcn.config import (Config, ConfigError, DataConfig, GoalConfig, GraphConfig, ModelConfig, PurposiveConfig,
                           TrainConfig, validate)
from ssagcn.data.batches import collate
from ssagcn.evaluation.evaluate import evaluate
from ssagcn.models.graph import build_graphs
from ssagcn.training.goal import goal_cell, goal_target
from ssagcn.models.ssagcn import SSAGCN, Gaussian2D
from ssagcn.evaluation.predictors import ModelPredictor
from ssagcn.training import stage_config, train_sampler
from ssagcn.sampling import GOAL, goal_gaussians
from ssagcn.sampling.goal import cell_spread, weighted_kmeans
from ssagcn.data.scenes import Scene, SceneBank, scene_bank
from ssagcn.models.scene_attention import SceneInputs
from ssagcn.training.trainer import TrajectoryDataModule
from tests.conftest import write_scene


def test_weighted_kmeans_by_hand():
    """Cells z on a line, world points 10 z, masses .1 .1 .2 .4 .2: farthest-first from the most
    likely cell (z = 11) picks z = 0; Lloyd then gives {0, 1} (mass .2, mean .5) and {10, 11, 12}
    (mass .8, mean (2 + 4.4 + 2.4) / .8 = 11), returned largest mass first. K=1 is the weighted mean."""
    z = torch.tensor([[0.0, 0.0], [1.0, 0.0], [10.0, 0.0], [11.0, 0.0], [12.0, 0.0]])
    p = torch.tensor([[0.1, 0.1, 0.2, 0.4, 0.2]])
    torch.testing.assert_close(weighted_kmeans(p, 10 * z[None], z, 2), torch.tensor([[[11.0, 0.0], [0.5, 0.0]]]))
    torch.testing.assert_close(weighted_kmeans(p, 10 * z[None], z, 1), (p[0, :, None] * z).sum(0)[None, None])


def test_weighted_kmedians_by_hand():
    """k-medians (goal.cluster=median) moves each centre to its cells' weighted geometric median.
    K=1 on 0, 1, 10 (equal masses): the median 1, where the mean is 11 / 3. K=2 on 0, 1, 2, 10, 11, 30
    (masses .1 .3 .1 .2 .2 .1): farthest-first starts at 1 and 30; {0, 1, 2, 10, 11} stays nearer 1
    through the first (mean) step, centre 5.22, and its weighted median is 2 (cumulative .1 .4 .5 of .9)."""
    z = torch.tensor([[0.0, 0.0], [1.0, 0.0], [10.0, 0.0]])
    p = torch.full((1, 3), 1 / 3)
    torch.testing.assert_close(weighted_kmeans(p, z[None], z, 1, cluster="median"), torch.tensor([[[1.0, 0.0]]]))
    torch.testing.assert_close(weighted_kmeans(p, z[None], z, 1), torch.tensor([[[11 / 3, 0.0]]]))
    z = torch.tensor([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [10.0, 0.0], [11.0, 0.0], [30.0, 0.0]])
    p = torch.tensor([[0.1, 0.3, 0.1, 0.2, 0.2, 0.1]])
    torch.testing.assert_close(weighted_kmeans(p, z[None], z, 2, cluster="median"),
                               torch.tensor([[[2.0, 0.0], [30.0, 0.0]]]), atol=1e-4, rtol=0)
    with pytest.raises(ValueError, match="cluster must be"):
        weighted_kmeans(p, z[None], z, 2, cluster="medoid")


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000), st.floats(0.0, 6.3), st.floats(-50.0, 50.0))
def test_kmedians_lowers_the_expected_distance_and_is_rigid_invariant(seed, angle, shift):
    """On a random heatmap over a random 6 x 6 grid's world points: one k-medians centre has an
    expected distance to the cells no larger than the k-means centre's, the plain distance without
    ``spread`` and the distance smoothed by the cells' extent with it (Weiszfeld steps descend from
    the mean); and rotating and translating the world points leaves the centres' z unchanged, for
    k-means too (the grid's exact ties go to the lower-numbered centre, whatever the rounding)."""
    gen = torch.Generator().manual_seed(seed)
    t = torch.linspace(-2.0, 2.0, 6)
    z = torch.stack(torch.meshgrid(t, t, indexing="ij"), -1).reshape(-1, 2)
    A = torch.randn(2, 2, generator=gen, dtype=torch.float64)
    world = (z.double() @ A.T + 3.0)[None]
    p = torch.softmax(2 * torch.randn(1, 36, generator=gen, dtype=torch.float64), -1)
    spread = cell_spread(world)

    def expected_distance(c: torch.Tensor, s: torch.Tensor | float) -> float:
        d2 = ((world[0] - (c.double() @ A.T + 3.0)) ** 2).sum(-1)
        return float((p[0] * (d2 + s).sqrt()).sum())

    mean = weighted_kmeans(p, world, z.double(), 1)[0, 0]
    for s in (None, spread):
        med = weighted_kmeans(p, world, z.double(), 1, cluster="median", spread=s)[0, 0]
        s = 0.0 if s is None else s
        assert expected_distance(med, s) <= expected_distance(mean, s) + 1e-9
    R = torch.tensor([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]], dtype=torch.float64)
    moved = world @ R.T + shift
    for k, cluster in ((1, "median"), (3, "median"), (3, "mean")):
        torch.testing.assert_close(weighted_kmeans(p, moved, z.double(), k, cluster=cluster, spread=cell_spread(moved)),
                                   weighted_kmeans(p, world, z.double(), k, cluster=cluster, spread=spread),
                                   atol=1e-6, rtol=0)


@settings(max_examples=100, deadline=None)
@given(st.floats(0.0, 6.3), st.floats(-5.0, 5.0), st.floats(-5.0, 5.0), st.floats(0.01, 1000.0))
def test_a_tie_goes_to_the_lower_numbered_centre_whatever_the_rounding(angle, sx, sy, scale):
    """Three cells on a line, equal masses: farthest-first starts at the first and the last, and the
    middle cell is exactly as far from both; it joins centre 0 (the lower number), so the goals are
    z = 0.5 (mass 2/3) and z = 2, for every rotation, scale and shift (up to 5 times the cells'
    extent) of the world points in float32, where rounding alone would otherwise decide
    (KMEANS_TIE_BIAS)."""
    z = torch.tensor([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    R = torch.tensor([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
    world = (scale * (z @ R.T + torch.tensor([sx, sy])))[None]
    for cluster in ("mean", "median"):
        torch.testing.assert_close(weighted_kmeans(torch.full((1, 3), 1 / 3), world, z, 2, cluster=cluster),
                                   torch.tensor([[[0.5, 0.0], [2.0, 0.0]]]))


def test_cell_spread_of_a_grid():
    """A square grid of step h: a cell is an h x h square, mean squared distance to its centre h^2 / 6;
    sheared by the world map, (|u|^2 + |v|^2) / 12 of its two steps."""
    t = torch.linspace(-1.0, 1.0, 5)  # step 0.5
    z = torch.stack(torch.meshgrid(t, t, indexing="ij"), -1).reshape(-1, 2)
    torch.testing.assert_close(cell_spread(3 * z[None]), torch.tensor([1.5**2 / 6]))
    shear = torch.tensor([[1.0, 2.0], [0.0, 1.0]])
    torch.testing.assert_close(cell_spread((z @ shear.T)[None]), torch.tensor([(0.5**2 * 5 + 0.5**2) / 12]))
    with pytest.raises(ValueError, match="square grid"):
        cell_spread(torch.zeros(1, 5, 2))


def test_weighted_kmeans_clusters_by_world_distance():
    """World points (z_x, 100 z_y): (0, 0) is 3 from (3, 0) but 100 from (0, 1) in the world, although
    1 from (0, 1) in z; the clusters are {(0, 0), (3, 0)} (mass 2/3, mean z (1.5, 0)) and {(0, 1)}."""
    z = torch.tensor([[0.0, 0.0], [0.0, 1.0], [3.0, 0.0]])
    world = z * torch.tensor([1.0, 100.0])
    c = weighted_kmeans(torch.full((1, 3), 1 / 3), world[None], z, 2)
    torch.testing.assert_close(c, torch.tensor([[[1.5, 0.0], [0.0, 1.0]]]))


def _lloyd_reference(p: torch.Tensor, points: torch.Tensor, z: torch.Tensor, k: int, iters: int = 15) -> torch.Tensor:
    """Farthest-first + Lloyd for one agent, with explicit distances (the unbatched algorithm)."""
    chosen = [int(p.argmax())]
    d = ((points - points[chosen[0]]) ** 2).sum(-1)
    for _ in range(1, k):
        chosen.append(int((p * d).argmax()))
        d = torch.minimum(d, ((points - points[chosen[-1]]) ** 2).sum(-1))
    cw, cz = points[chosen].clone(), z[chosen].clone()
    mass = torch.zeros(k)
    for _ in range(iters):
        assign = ((points[:, None] - cw[None]) ** 2).sum(-1).argmin(1)
        for c in range(k):
            w = p * (assign == c)
            mass[c] = w.sum()
            if mass[c] > 1e-12:
                cw[c], cz[c] = (w[:, None] * points).sum(0) / mass[c], (w[:, None] * z).sum(0) / mass[c]
    return cz[mass.argsort(descending=True)]


def test_weighted_kmeans_is_the_batched_lloyd_algorithm():
    """On random heatmaps over 49 random cells (not a lattice, so no cell is equidistant from two
    centres and tie-breaking plays no part) with a per-agent affine world map (pixel-sized
    offsets), the batched k-means returns the unbatched algorithm's centres: shape (A, K, 2), K
    distinct goals, the same result on every call."""
    gen = torch.Generator().manual_seed(0)
    z = (torch.rand(49, 2, generator=gen) - 0.5) * 5.2
    p = torch.softmax(3 * torch.randn(4, 49, generator=gen), -1)
    F_ = torch.randn(4, 2, 2, generator=gen) * 20
    points = 1000 + torch.randn(4, 1, 2, generator=gen) * 300 + torch.einsum("aij,qj->aqi", F_, z)
    out = weighted_kmeans(p, points, z, 6)
    assert out.shape == (4, 6, 2)
    assert torch.equal(out, weighted_kmeans(p, points, z, 6))
    with pytest.MonkeyPatch.context() as mp:  # blocks of agents give each agent the same centres
        mp.setattr(ssagcn.sampling.goal, "KMEANS_BLOCK_CELLS", 3 * 49)
        assert torch.equal(weighted_kmeans(p, points, z, 6), out)
    for a in range(4):
        torch.testing.assert_close(out[a], _lloyd_reference(p[a], points[a], z, 6), atol=1e-4, rtol=0)
        assert torch.cdist(out[a], out[a]).add(torch.eye(6)).min() > 1e-4  # K distinct goals


def test_goal_cell_by_hand():
    """Grid of 5 x 5 cells over [-2, 2]^2 (z = -2, -1, 0, 1, 2 per axis), F = identity: the endpoint
    offset (1, -2) is cell (3, 0) = 15; (5, 0.4) is clamped to (2, 0.4), cell (4, 2) = 22."""
    model = build_model(Config(model=ModelConfig(target="offset"), goal=GoalConfig(grid=5, box=2.0)))
    M = torch.eye(2).expand(1, 12, 2, 2, 2).clone()
    obs = torch.zeros(1, 8, 2, 2)
    future = torch.zeros(1, 12, 2, 2)
    future[0, -1] = torch.tensor([[1.0, -2.0], [5.0, 0.4]])
    assert goal_cell(model, M, obs, torch.zeros(1, 2, 2), future).tolist() == [[15, 22]]


def test_goal_soft_label_by_hand():
    """The same 5 x 5 grid (spacing 1), sigma 1 cell: the endpoint (1, -2) sits on cell (3, 0), so
    its label there is 1 / Z with Z = sum over cells of exp(-d^2 / 2) = (sum_i exp(-(i - 3)^2 / 2))
    (sum_j exp(-j^2 / 2)); (0.5, 0) lies halfway between cells (2, 2) and (3, 2), which get equal
    weight. The label sums to one; sigma -> 0 puts it all on goal_cell's cell."""
    model = build_model(Config(model=ModelConfig(target="offset"), goal=GoalConfig(grid=5, box=2.0, label_sigma=1.0)))
    M = torch.eye(2).expand(1, 12, 2, 2, 2).clone()
    obs = torch.zeros(1, 8, 2, 2)
    future = torch.zeros(1, 12, 2, 2)
    future[0, -1] = torch.tensor([[1.0, -2.0], [0.5, 0.0]])
    label = goal_target(model, M, obs, torch.zeros(1, 2, 2), future)
    g = torch.exp(-torch.arange(5.0) ** 2 / 2)
    z_norm = (g[[3, 2, 1, 0, 1]].sum() * g.sum()).item()
    assert label[0, 0, 15].item() == pytest.approx(1 / z_norm)
    assert label[0, 1, 12].item() == pytest.approx(label[0, 1, 17].item())
    assert label[0, 1, 12].item() > label[0, 1, 7].item()
    torch.testing.assert_close(label.sum(-1), torch.ones(1, 2))
    sharp = build_model(Config(model=ModelConfig(target="offset"), goal=GoalConfig(grid=5, box=2.0, label_sigma=1e-3)))
    cells = goal_cell(model, M, obs, torch.zeros(1, 2, 2), future)
    assert goal_target(sharp, M, obs, torch.zeros(1, 2, 2), future)[0, 0].argmax().item() == cells[0, 0].item() == 15


def test_walkable_lookup_goes_through_the_homography(tmp_path):
    """write_scene: 64 x 48 px, obstacle columns 40-47, world = (0.5 u - 16, 0.5 v - 12). Pixel
    (20, 10) is walkable, (44, 20) is not, and a point off the image reads 0 in both channels."""
    scene = Scene.from_folder(write_scene(tmp_path / "s"))
    bank = SceneBank.from_scenes(["f.txt"], [scene], [0], ModelConfig(), goal=GoalConfig(grid=4, map_size=64))
    assert bank.walkable.shape == (1, 2, 64, 64)
    pix = torch.tensor([[20.0, 10.0], [44.0, 20.0]])
    world = torch.cat([0.5 * pix - torch.tensor([16.0, 12.0]), torch.tensor([[100.0, 100.0]])])
    inputs = bank.inputs(np.zeros(1, np.int64), torch.zeros(1, 8, 1, 2), torch.ones(1, 1, dtype=torch.bool))
    v = inputs.walkable_at(world[None, None])  # (1, 1, 2, 3)
    torch.testing.assert_close(v[0, 0], torch.tensor([[1.0, 0.0, 0.0], [1.0, 1.0, 0.0]]))


def test_walkable_lookup_through_a_perspective_homography():
    """walkable_at under a perspective world -> grid map equals bilinear reads at the points
    projected one by one (numpy, float64); points behind the horizon (w <= 0) read 0. The affine fast
    path equals the general one: an affine H and the same map scaled by 2 (last row 2 * [0, 0, 1],
    which takes the general path) read the same values."""
    import torch.nn.functional as F

    torch.manual_seed(0)
    maps = torch.rand(1, 2, 9, 11)
    H = torch.tensor([[0.2, 0.05, -0.3], [-0.04, 0.25, 0.1], [0.3, -0.2, 1.0]])
    points = torch.randn(1, 3, 40, 2) * 4  # some far enough out that w <= 0
    inputs = SceneInputs(maps, H[None], torch.zeros(1, dtype=torch.long), torch.zeros(1, 8, 3, 2),
                         torch.ones(1, 3, dtype=torch.bool), walkable=maps)
    got = inputs.walkable_at(points)  # (1, 3, 2, 40)
    h = np.concatenate([points.reshape(-1, 2).double().numpy(), np.ones((120, 1))], 1) @ H.double().numpy().T
    behind = h[:, 2] <= 1e-9
    assert 0 < behind.sum() < 120
    uv = np.clip(h[:, :2] / np.where(behind, 1.0, h[:, 2])[:, None], -2, 2)
    uv[behind] = 2.0
    want = F.grid_sample(maps, torch.from_numpy(uv).float().reshape(1, -1, 1, 2), align_corners=False)
    torch.testing.assert_close(got[0].permute(1, 0, 2).reshape(2, -1), want.reshape(2, -1), atol=1e-5, rtol=1e-5)
    assert (got[0].permute(1, 0, 2).reshape(2, -1)[:, torch.from_numpy(behind)] == 0).all()
    affine = H.clone()
    affine[2] = torch.tensor([0.0, 0.0, 1.0])
    one = dataclasses.replace(inputs, world_to_grid=affine[None])
    two = dataclasses.replace(inputs, world_to_grid=2 * affine[None])
    torch.testing.assert_close(one.walkable_at(points), two.walkable_at(points), atol=1e-6, rtol=1e-6)


def test_scene_inputs_carry_only_the_windows_scenes(tmp_path):
    """SceneBank.inputs for windows of two files of different scenes: windows of the second scene
    only get that scene's maps alone (index 0); windows of both get every scene, numbered as in the
    bank, and read each window's own mask."""
    scenes = [Scene.from_folder(write_scene(tmp_path / "a", metres_per_pixel=0.5)),
              Scene.from_folder(write_scene(tmp_path / "b", metres_per_pixel=0.25))]
    bank = SceneBank.from_scenes(["a.txt", "b.txt"], scenes, [0, 1], ModelConfig(), goal=GoalConfig(grid=4, map_size=64))
    pos, mask = torch.zeros(2, 8, 1, 2), torch.ones(2, 1, dtype=torch.bool)
    second = bank.inputs(np.array([1, 1]), pos, mask)
    assert torch.equal(second.walkable, bank.walkable[1:]) and torch.equal(second.world_to_grid, bank.world_to_grid[1:])
    assert second.index.tolist() == [0, 0]
    both = bank.inputs(np.array([1, 0]), pos, mask)
    assert torch.equal(both.walkable, bank.walkable) and both.index.tolist() == [1, 0]
    # world (14, 0) is pixel 60 of scene a (walkable) and pixel 120 of scene b (off its 64 px image)
    v = both.walkable_at(torch.tensor([14.0, 0.0]).expand(2, 1, 1, 2))
    torch.testing.assert_close(v[:, 0, :, 0], torch.tensor([[0.0, 0.0], [1.0, 1.0]]))


def test_class_channels_are_area_fractions_read_through_the_homography(tmp_path):
    """A 4 x 4 px class map (identity homography), labels by quadrant: top-left 1, top-right 2,
    bottom-left 1 and 3 in a checkerboard, bottom-right 0; with goal.classes (3, 1) and 2 x 2 maps the
    channels are [walkable, inside, class 3, class 1] area fractions per quadrant. Read at the centre
    of each quadrant (world = pixels), they are those fractions; the walkable mask is the class map's
    {1, 2}."""
    from PIL import Image

    from ssagcn.data.scenes import read_class_map

    labels = np.array([[1, 1, 2, 2], [1, 1, 2, 2], [1, 3, 0, 0], [3, 1, 0, 0]], np.uint8)
    folder = tmp_path / "s"
    folder.mkdir()
    Image.fromarray(np.isin(labels, (1, 2)).astype(np.uint8)).save(folder / "walkable.png")
    Image.fromarray(labels).save(folder / "classes.png")
    np.savetxt(folder / "H.txt", np.eye(3))
    scene = Scene.from_folder(folder)
    np.testing.assert_array_equal(scene.classes, labels)
    np.testing.assert_array_equal(read_class_map(folder / "classes.png"), labels)
    bank = SceneBank.from_scenes(["f.txt"], [scene], [0], ModelConfig(), goal=GoalConfig(grid=4, map_size=2, classes=(3, 1)))
    assert bank.walkable.shape == (1, 4, 2, 2)
    inputs = bank.inputs(np.zeros(1, np.int64), torch.zeros(1, 8, 1, 2), torch.ones(1, 1, dtype=torch.bool))
    centres = torch.tensor([[0.5, 0.5], [2.5, 0.5], [0.5, 2.5], [2.5, 2.5]])  # (u, v): TL, TR, BL, BR
    v = inputs.walkable_at(centres[None, None])[0, 0]  # (4 channels, 4 points)
    expected = torch.tensor([[1.0, 1.0, 0.5, 0.0], [1.0, 1.0, 1.0, 1.0], [0.0, 0.0, 0.5, 0.0], [1.0, 0.0, 0.5, 0.0]])
    torch.testing.assert_close(v, expected)
    model = build_model(Config(goal=GoalConfig(grid=4, hidden=4, classes=(3, 1))))
    assert GOAL.head(model).conv1.in_channels == 3 + 4
    # a scene without a class map, or inputs built for another model, are clear errors
    (folder / "classes.png").unlink()
    with pytest.raises(ValueError, match="no class map"):
        SceneBank.from_scenes(["f"], [Scene.from_folder(folder)], [0], ModelConfig(), goal=GoalConfig(grid=4, classes=(1,)))
    obs = torch.zeros(1, 8, 1, 2)
    g = Gaussian2D(torch.zeros(1, 12, 1, 2), torch.ones(1, 12, 1, 2), torch.zeros(1, 12, 1))
    with pytest.raises(ValueError, match="carry 2 map channels but the model reads 4"):
        goal_gaussians(model, obs, g, 20, obs[:, -1], _flat_scene(obs, torch.ones(1, 1, dtype=torch.bool)),
                       torch.ones(1, 1, dtype=torch.bool))


def test_class_map_errors(tmp_path):
    from PIL import Image

    from ssagcn.data.scenes import SceneError, read_class_map

    Image.fromarray(np.zeros((4, 4, 3), np.uint8)).save(tmp_path / "rgb.png")
    with pytest.raises(SceneError, match="one channel of integer labels"):
        read_class_map(tmp_path / "rgb.png")
    mask = np.ones((4, 4), bool)
    with pytest.raises(SceneError, match="class map has shape"):
        Scene(np.eye(3), mask=mask, classes=np.zeros((4, 5), np.uint8))
    with pytest.raises(SceneError, match="integer class labels"):
        Scene(np.eye(3), mask=mask, classes=np.zeros((4, 4), np.float32))
    plain = Scene(np.eye(3), mask=mask)
    assert Scene(np.eye(3), mask=mask, classes=np.ones((4, 4), np.uint8)).content_key() != plain.content_key()
    for bad in ((1, 1), (-1,)):
        with pytest.raises(ConfigError, match="goal.classes"):
            validate(Config(goal=GoalConfig(grid=4, classes=bad)))


def test_refine_heatmap_by_hand():
    """A 2 x 2 heatmap (cells z = +-1, world points 10 z + 5) refined twice: a 3 x 3 grid whose corner
    logits stay, edge cells take the mean of their two corners, the centre the mean of all four;
    the points are the same affine map of the refined z, and the probabilities sum to one. Factor 1
    is the softmax of the cells themselves."""
    from ssagcn.sampling.goal import refine_heatmap

    z = torch.tensor([[-1.0, -1.0], [-1.0, 1.0], [1.0, -1.0], [1.0, 1.0]])  # cell q = i * G + j
    logits = torch.tensor([[0.0, 2.0, 4.0, 6.0]])
    points = (10 * z + 5)[None]
    p, pts, fz = refine_heatmap(logits, points, z, 2)
    expected = torch.tensor([0.0, 1.0, 2.0, 2.0, 3.0, 4.0, 4.0, 5.0, 6.0])
    torch.testing.assert_close(p, torch.softmax(expected, 0)[None])
    t = torch.tensor([-1.0, 0.0, 1.0])
    torch.testing.assert_close(fz, torch.stack(torch.meshgrid(t, t, indexing="ij"), -1).reshape(-1, 2))
    torch.testing.assert_close(pts, (10 * fz + 5)[None])
    p1, pts1, z1 = refine_heatmap(logits, points, z, 1)
    torch.testing.assert_close(p1, torch.softmax(logits, -1))
    assert pts1 is points and z1 is z
    with pytest.raises(ValueError, match="not a square grid"):
        refine_heatmap(torch.zeros(1, 5), torch.zeros(1, 5, 2), torch.zeros(5, 2), 2)
    with pytest.raises(ConfigError, match="goal.refine"):
        validate(Config(goal=GoalConfig(grid=4, refine=0)))


def _flat_scene(obs: torch.Tensor, mask: torch.Tensor) -> SceneInputs:
    """Scene inputs whose walkable maps are 1 everywhere."""
    return SceneInputs(torch.zeros(1, 0, 1, 1), torch.eye(3)[None], torch.zeros(obs.shape[0], dtype=torch.long),
                       obs, mask, torch.ones(1, 2, 8, 8))


def test_untrained_heatmap_centre_is_the_mean():
    """With the network's output zeroed the logits are the standard-normal log density, symmetric
    on the grid: the single K=1 goal is z = 0, i.e. the sample is the predicted mean at every step."""
    torch.manual_seed(0)
    model = build_model(Config(model=ModelConfig(target="displacement"), goal=GoalConfig(grid=9, hidden=4)))
    with torch.no_grad():
        GOAL.head(model).out.weight.zero_()
        GOAL.head(model).out.bias.zero_()
    gen = torch.Generator().manual_seed(0)
    obs = torch.cumsum(torch.randn(2, 8, 3, 2, generator=gen) * 0.3 + 0.4, 1)
    g = Gaussian2D(torch.randn(2, 12, 3, 2, generator=gen) * 0.1 + 0.4, torch.rand(2, 12, 3, 2, generator=gen) + 0.1,
                   torch.rand(2, 12, 3, generator=gen) - 0.5)
    mask = torch.tensor([[True, True, False], [True, True, True]])
    heading = model.to_positions(obs, g.mu)[:, -1] - obs[:, -1]
    one = goal_gaussians(model, obs, g, 1, heading, _flat_scene(obs, mask), mask)
    torch.testing.assert_close(one[0], g.mu, atol=1e-5, rtol=0)
    many = goal_gaussians(model, obs, g, 6, heading, _flat_scene(obs, mask), mask)
    assert many.shape == (6, 2, 12, 3, 2) and torch.isfinite(many).all()


def _random_goal_case(refine: int = 1, point: str = "expected", members: int = 1, order: str = "mass",
                      target: str = "displacement", bridge: str = "quantile"):
    """A random goal head on 3 agents (the middle one padded) and its inputs."""
    torch.manual_seed(0)
    model = build_model(Config(model=ModelConfig(target=target),
                               goal=GoalConfig(grid=9, hidden=4, refine=refine, point=point, members=members,
                                               order=order, bridge=bridge)))
    gen = torch.Generator().manual_seed(1)
    obs = torch.cumsum(torch.randn(1, 8, 3, 2, generator=gen) * 0.3 + 0.4, 1)
    g = Gaussian2D(torch.randn(1, 12, 3, 2, generator=gen) * 0.1 + 0.4, torch.rand(1, 12, 3, 2, generator=gen) + 0.1,
                   torch.rand(1, 12, 3, generator=gen) - 0.5)
    mask = torch.tensor([[True, False, True]])
    heading = model.to_positions(obs, g.mu)[:, -1] - obs[:, -1]
    return model, obs, g, mask, heading, _flat_scene(obs, mask)


def test_goal_samples_of_padded_agents_are_the_mean():
    """A random heatmap, K = 6: a padded agent (mask False) gets z = 0 (its Gaussian mean at every
    step), each real agent 6 different goals; the sampler is deterministic."""
    model, obs, g, mask, heading, scene = _random_goal_case(refine=2)
    with torch.no_grad():
        s = goal_gaussians(model, obs, g, 6, heading, scene, mask)
        again = goal_gaussians(model, obs, g, 6, heading, scene, mask)
    assert s.shape == (6, 1, 12, 3, 2) and torch.equal(s, again)
    torch.testing.assert_close(s[:, 0, :, 1], g.mu[0, :, 1].expand(6, -1, -1), atol=0, rtol=0)
    for n in (0, 2):
        end = s[:, 0, -1, n]
        assert torch.cdist(end, end).add(torch.eye(6)).min() > 1e-5


def test_order_goals_by_hand():
    """Goals (mass order) (0.5, 0), (-1, 2), (1, -1), (-1, 0.5): "along" sorts by z_1, the tie at
    -1 kept in mass order: (-1, 2), (-1, 0.5), (0.5, 0), (1, -1); "across" sorts by z_2: (1, -1),
    (0.5, 0), (-1, 0.5), (-1, 2); "mass" keeps them. An unknown order is a config error."""
    from ssagcn.config import validate
    from ssagcn.sampling.goal import order_goals

    goals = torch.tensor([[[0.5, 0.0], [-1.0, 2.0], [1.0, -1.0], [-1.0, 0.5]]])
    assert order_goals(goals, "along").tolist() == [[[-1.0, 2.0], [-1.0, 0.5], [0.5, 0.0], [1.0, -1.0]]]
    assert order_goals(goals, "across").tolist() == [[[1.0, -1.0], [0.5, 0.0], [-1.0, 0.5], [-1.0, 2.0]]]
    assert torch.equal(order_goals(goals, "mass"), goals)
    with pytest.raises(ConfigError, match="goal.order must be one of mass, along, across"):
        validate(Config(goal=GoalConfig(grid=4, order="speed")))


@pytest.mark.parametrize("order", ["along", "across"])
def test_goal_order_renumbers_the_same_goals(order):
    """goal.order renumbers each agent's K goals and changes nothing else: per agent the samples are
    a permutation of the mass-ordered ones (so per-agent best-of-K is unchanged), numbered by the
    heading-frame coordinate of their final offset; the K=1 point is the same."""
    from ssagcn.sampling import goal_point
    from ssagcn.sampling import heading_scale

    forecasts = {}
    for o in ("mass", order):
        model, obs, g, mask, heading, scene = _random_goal_case(refine=2, order=o)
        with torch.no_grad():
            forecasts[o] = (goal_gaussians(model, obs, g, 6, heading, scene, mask),
                            goal_point(model, obs, g, heading, scene, mask))
    (by_mass, point), (renumbered, same_point) = forecasts["mass"], forecasts[order]
    assert torch.equal(point, same_point) and not torch.equal(by_mass, renumbered)
    Minv = torch.linalg.inv(heading_scale(g, heading)[0, -1])  # (N, 2, 2): the last step's offset -> z
    axis = {"along": 0, "across": 1}[order]
    for n in (0, 2):
        z_mass = torch.einsum("ij,kj->ki", Minv[n], by_mass[:, 0, -1, n] - g.mu[0, -1, n])
        z_new = torch.einsum("ij,kj->ki", Minv[n], renumbered[:, 0, -1, n] - g.mu[0, -1, n])
        assert (z_new[1:, axis] >= z_new[:-1, axis] - 1e-6).all()  # numbered by the coordinate
        perm = z_mass[:, axis].argsort(dim=0, stable=True)
        torch.testing.assert_close(renumbered[:, 0, :, n], by_mass[perm, 0, :, n], atol=0, rtol=0)


@pytest.mark.parametrize("refine", [1, 3])
def test_expected_goal_point_is_the_one_goal_sample(refine):
    """eval.point=goal with goal.point=expected: the heatmap's probability-weighted mean z, which is
    also the single weighted k-means centre, so the K=1 forecast equals the goal sampler's K=1
    sample; a padded agent keeps its Gaussian mean."""
    from ssagcn.sampling import goal_point

    model, obs, g, mask, heading, scene = _random_goal_case(refine)
    with torch.no_grad():
        point = goal_point(model, obs, g, heading, scene, mask)
        one = goal_gaussians(model, obs, g, 1, heading, scene, mask)[0]
    torch.testing.assert_close(point, one, atol=1e-5, rtol=0)
    torch.testing.assert_close(point[0, :, 1], g.mu[0, :, 1], atol=0, rtol=0)
    assert (point[0, :, 0] - g.mu[0, :, 0]).abs().max() > 1e-4  # the random heatmap moves it


def test_samples_and_point_share_one_heatmap_and_equal_the_separate_calls(monkeypatch):
    """forecast_positions with eval.point = the sampler = goal runs the heatmap network once and gives
    exactly the separate sample_positions and point_positions results."""
    import ssagcn.sampling.goal as goal_module
    from ssagcn.sampling import forecast_positions, point_positions, sample_positions

    model, obs, g, mask, heading, scene = _random_goal_case(refine=2)
    mean = model.to_positions(obs, g.mu)
    gen = torch.Generator()
    with torch.no_grad():
        want = (point_positions(model, obs, g, mean, "goal", scene, mask),
                sample_positions(model, obs, g, mean, 5, "goal", gen, scene, mask))
        calls = []
        real = goal_module.goal_inputs
        monkeypatch.setattr(goal_module, "goal_inputs", lambda *a, **k: calls.append(1) or real(*a, **k))
        point, samples = forecast_positions(model, obs, g, mean, 5, "goal", "goal", gen, scene, mask)
    assert len(calls) == 1
    assert torch.equal(point, want[0]) and torch.equal(samples, want[1])


@pytest.mark.parametrize("members", [1, 2])
def test_goal_logits_of_the_real_agents_only_equal_the_padded_batch(members):
    """goal_logits(mask=...) runs the network on the real agents only; its logits (per member too)
    and points are those of the whole padded batch at the mask, in mask order, and M is unchanged."""
    from ssagcn.sampling import goal_logits

    model, obs, g, padded, heading, scene = _random_goal_case(members=members)
    for mask in (padded, torch.ones_like(padded)):  # with all agents real the network reads them in place
        for per_member in (False, True):
            with torch.no_grad():
                full, M_full, points_full = goal_logits(model, obs, g, heading, scene, per_member=per_member)
                real, M, points = goal_logits(model, obs, g, heading, scene, per_member=per_member, mask=mask)
            assert real.shape == (*full.shape[:-3], int(mask.sum()), full.shape[-1])
            torch.testing.assert_close(real, full[..., mask, :], atol=1e-5, rtol=1e-5)
            assert torch.equal(M, M_full) and torch.equal(points, points_full[mask])


@pytest.mark.parametrize("slots, context, path", [(0, 0, 0), (5, 1, 1)])
def test_heatmap_network_is_its_plain_formulation(slots, context, path):
    """GoalHeatmap.forward_all (channels-last, conv1 split into its constant coordinate part and
    the scene part, the heatmap's logits folded into the placement maps' 1 x 1 product) equals the
    network written out plainly: conv1 over [coords, maps], the FiLM scale and shift, conv2, conv3, the residual context layers,
    then the heatmap's 1 x 1 output plus the prior and the placement maps plus their spiral prior
    and the heatmap's logits."""
    import torch.nn.functional as F

    from ssagcn.sampling.goal import GoalHeatmap

    torch.manual_seed(0)
    head = GoalHeatmap(8, 7, 2.5, 6, map_channels=3, context=context, path=path, slots=slots)
    B, N, G = 2, 3, 7
    features = torch.randn(B, N, head.film[0].in_features)
    maps = torch.rand(B, N, 3 * (1 + path), G * G)
    with torch.no_grad():
        logits, slot_logits = head.forward_all(features, maps)
        x = torch.cat([head.coords.expand(B * N, -1, -1, -1), maps.reshape(B * N, -1, G, G)], 1)
        scale, shift = head.film(features).reshape(B * N, 12, 1, 1).chunk(2, 1)
        h = F.relu(head.conv1(x) * (1 + scale) + shift)
        h = F.relu(head.conv3(F.relu(head.conv2(h))))
        for conv in head.context:
            h = h + F.relu(conv(h))
        want = head.out(h).reshape(B, N, G * G) + head.prior
        torch.testing.assert_close(logits, want, atol=1e-5, rtol=1e-5)
        if slots:
            want_slots = head.slot_out(h).reshape(B, N, slots, G * G) + head.slot_prior + want[:, :, None]
            torch.testing.assert_close(slot_logits, want_slots, atol=1e-5, rtol=1e-5)
            assert slot_logits.is_contiguous()  # the softmax over the cells reads it in place
        else:
            assert slot_logits is None
        torch.testing.assert_close(head(features, maps), want, atol=1e-5, rtol=1e-5)


def test_mode_goal_point_is_the_most_probable_cell():
    """goal.point=mode: the agent's z is the heatmap's most probable cell, by hand from the logits:
    the forecast is mu + M z_q at every step (M the heading-frame factors)."""
    from ssagcn.sampling import goal_logits, goal_point

    model, obs, g, mask, heading, scene = _random_goal_case(point="mode")
    with torch.no_grad():
        point = goal_point(model, obs, g, heading, scene, mask)
        logits, M, _ = goal_logits(model, obs, g, heading, scene)
    z = GOAL.head(model).z[logits[0, 0].argmax()]
    torch.testing.assert_close(point[0, :, 0], g.mu[0, :, 0] + torch.einsum("pij,j->pi", M[0, :, 0], z))


def test_heatmap_median_by_hand_and_its_properties():
    """heatmap_median, hand-worked: on a line the weighted median cell (not the mean); the Fermat
    point of an equilateral triangle (its centre); one cell with most of the mass is the median
    (Weiszfeld's majority rule). Properties: the weighted distance sum is not above the mean's, and
    translating or rotating the world points moves the median alike (z fixed)."""
    from ssagcn.sampling.goal import heatmap_median

    line = torch.tensor([[[0.0, 0.0], [1.0, 0.0], [10.0, 0.0]]])
    z = line[0] / 10  # any affine map of the points: the answer is read in z
    p = torch.tensor([[0.4, 0.35, 0.25]])
    torch.testing.assert_close(heatmap_median(p, line, z, iters=200), z[1:2], atol=1e-4, rtol=0)  # mean: 2.85
    tri = torch.tensor([[[0.0, 0.0], [2.0, 0.0], [1.0, 3**0.5]]])
    torch.testing.assert_close(heatmap_median(torch.full((1, 3), 1 / 3), tri, tri[0]),
                               torch.tensor([[1.0, 3**0.5 / 3]]), atol=1e-5, rtol=0)
    torch.testing.assert_close(heatmap_median(torch.tensor([[0.6, 0.2, 0.2]]), tri, tri[0], iters=200), tri[0, :1],
                               atol=1e-3, rtol=0)

    gen = torch.Generator().manual_seed(0)
    zq = torch.randn(40, 2, generator=gen, dtype=torch.float64)
    pw = torch.softmax(torch.randn(5, 40, generator=gen, dtype=torch.float64), -1)
    A = torch.tensor([[1.0, 0.5], [0.0, 2.0]], dtype=torch.float64)  # world point = 7 + A z
    pts = (7.0 + zq @ A.T)[None].expand(5, -1, -1)
    cost = lambda x: (pw * (pts - x[:, None]).norm(dim=-1)).sum(-1)  # noqa: E731
    med = heatmap_median(pw, pts, zq, iters=100)
    world, expected = 7.0 + med @ A.T, torch.einsum("aq,aqi->ai", pw, pts)
    assert (cost(world) <= cost(expected) + 1e-12).all() and (cost(world) < cost(expected) - 1e-4).any()
    for dx in (-0.05, 0.0, 0.05):  # a minimum of the convex cost
        for dy in (-0.03, 0.03):
            assert (cost(world) <= cost(world + torch.tensor([dx, dy], dtype=torch.float64)) + 1e-9).all()
    c, s_ = np.cos(0.7), np.sin(0.7)
    R = torch.tensor([[c, -s_], [s_, c]], dtype=torch.float64)
    moved = heatmap_median(pw, pts @ R.T + torch.tensor([1e4, -3e3], dtype=torch.float64), zq, iters=100)
    torch.testing.assert_close(moved, med, atol=1e-6, rtol=0)


def test_median_goal_point_is_mu_plus_M_times_the_heatmap_median():
    """goal.point=median: the agent's z is heatmap_median of its refined heatmap, applied at every
    step as mu + M z; padded agents keep their Gaussian mean; it differs from the expected point."""
    from ssagcn.sampling import goal_point
    from ssagcn.sampling.goal import goal_heatmap, heatmap_median

    model, obs, g, mask, heading, scene = _random_goal_case(refine=2, point="median")
    with torch.no_grad():
        point = goal_point(model, obs, g, heading, scene, mask)
        M, p, cells, cz, _ = goal_heatmap(model, obs, g, heading, scene, mask)
    z = heatmap_median(p, cells, cz)
    torch.testing.assert_close(point[0, :, 0], g.mu[0, :, 0] + torch.einsum("pij,j->pi", M[0, :, 0], z[0]),
                               atol=1e-5, rtol=0)
    torch.testing.assert_close(point[0, :, 1], g.mu[0, :, 1], atol=0, rtol=0)
    assert (z - p @ cz).abs().max() > 1e-4


def test_goal_point_through_the_evaluator_and_its_errors(tmp_path):
    """ModelPredictor(point="goal") returns the goal path as its K=1 forecast and the same samples;
    eval.point is validated: an unknown name, a sampler without a point forecast, or goal on a
    model without a goal head are refused."""
    from ssagcn.sampling import point_positions

    model, obs, g, mask, heading, scene = _random_goal_case()
    mean = model.to_positions(obs, g.mu)
    with torch.no_grad():
        goal = point_positions(model, obs, g, mean, "goal", scene, mask)
    assert torch.equal(point_positions(model, obs, g, mean, "mean", scene, mask), mean)
    assert (goal - mean).abs().max() > 1e-4
    for bad, message in ((Config(eval=dataclasses.replace(Config().eval, point="nope")), "eval.point must be one of"),
                         (Config(eval=dataclasses.replace(Config().eval, point="halton")), "eval.point must be one of"),
                         (Config(eval=dataclasses.replace(Config().eval, point="goal")), "needs a model trained"),
                         (Config(goal=GoalConfig(grid=6, point="centre")), "goal.point must be one of expected, median, mode")):
        with pytest.raises(ConfigError, match=message):
            validate(bad)


def test_ensemble_is_the_mean_probability_of_its_members():
    """GoalEnsemble: log of the members' mean softmax; with identical members, the member's own
    log-softmax (so K goals do not change); members start from different weights."""
    from ssagcn.sampling import GoalEnsemble

    torch.manual_seed(0)
    ens = GoalEnsemble(8, 6, 2.0, 4, members=3)
    feats, maps = torch.randn(2, 3, 18), torch.rand(2, 3, 2, 36)
    each = ens.member_logits(feats, maps)
    assert each.shape == (3, 2, 3, 36) and not torch.allclose(each[0], each[1])
    expected = torch.log(torch.softmax(each, -1).mean(0))
    torch.testing.assert_close(ens(feats, maps), expected, atol=1e-5, rtol=0)
    for m in ens.members[1:]:
        m.load_state_dict(ens.members[0].state_dict())
    torch.testing.assert_close(ens(feats, maps), torch.log_softmax(ens.members[0](feats, maps), -1), atol=1e-5, rtol=0)
    model = build_model(Config(goal=GoalConfig(grid=6, members=2)))
    assert isinstance(GOAL.head(model), GoalEnsemble) and len(GOAL.head(model).members) == 2


def test_context_layers_widen_the_heatmaps_view():
    """Three layers (dilations 1, 1, 2) see 4 cells to each side: a mask change at cell (0, 0) moves
    the logit of (0, 4) but not of (0, 5) or (0, 12). goal.context=2 adds dilations 4 and 8 (16 cells
    to each side), so (0, 12) moves too; goal.context=0 keeps the old parameter names."""
    from ssagcn.sampling import GoalHeatmap

    def moved(context: int) -> list[bool]:
        torch.manual_seed(0)
        net = GoalHeatmap(8, 24, 2.6, 8, context=context)
        feats, maps = torch.randn(1, 1, 18), torch.rand(1, 1, 2, 576)
        changed = maps.clone()
        changed[..., 0, 0] += 1.0
        diff = (net(feats, changed) - net(feats, maps)).abs()[0, 0]
        return [bool(diff[j] > 1e-7) for j in (4, 5, 12)]

    assert moved(0) == [True, False, False]
    assert moved(2) == [True, True, True]
    assert not any("context" in k for k in GoalHeatmap(8, 6, 2.0, 4).state_dict())


def test_path_points_feed_the_mask_on_the_way_to_each_cell(monkeypatch):
    """goal.path = 2: besides the scene channels at each cell's point p, the heatmap reads them
    at last + (p - last) / 3 and last + 2 (p - last) / 3 (last: the last observed position), in
    that order, 2 * 3 map inputs in all; goal.path = 0 keeps the old first layer."""
    from ssagcn.sampling import GoalHeatmap
    from ssagcn.sampling import goal_logits

    torch.manual_seed(0)
    model = build_model(Config(model=ModelConfig(target="displacement"), goal=GoalConfig(grid=5, hidden=4, path=2)))
    assert GOAL.head(model).conv1.in_channels == 3 + 2 * 3
    assert GoalHeatmap(8, 5, 2.6, 4).conv1.in_channels == 3 + 2
    obs = torch.cumsum(torch.randn(1, 8, 2, 2) * 0.3 + 0.4, 1)
    g = Gaussian2D(torch.randn(1, 12, 2, 2) * 0.1 + 0.4, torch.rand(1, 12, 2, 2) + 0.1, torch.rand(1, 12, 2) - 0.5)
    mask = torch.ones(1, 2, dtype=torch.bool)
    scene = SceneInputs(torch.zeros(1, 0, 1, 1), torch.diag(torch.tensor([1 / 8, 1 / 8, 1.0]))[None],
                        torch.zeros(1, dtype=torch.long), obs, mask, torch.rand(1, 2, 16, 16))
    seen = {}
    forward = GoalHeatmap.forward

    def recording(net, features, maps):
        seen["maps"] = maps
        return forward(net, features, maps)

    monkeypatch.setattr(GoalHeatmap, "forward", recording)
    heading = model.to_positions(obs, g.mu)[:, -1] - obs[:, -1]
    _, _, points = goal_logits(model, obs, g, heading, scene)
    last = obs[:, -1][:, :, None]
    expected = torch.cat([scene.walkable_at(points), scene.walkable_at(last + (points - last) / 3),
                          scene.walkable_at(last + 2 * (points - last) / 3)], 2)
    assert seen["maps"].shape == (1, 2, 6, 25)
    torch.testing.assert_close(seen["maps"], expected, atol=1e-5, rtol=0)
    assert not torch.allclose(seen["maps"][:, :, :2], seen["maps"][:, :, 2:4], atol=1e-3)


def test_clear_errors(tmp_path):
    obs = torch.zeros(1, 8, 1, 2)
    g = Gaussian2D(torch.zeros(1, 12, 1, 2), torch.ones(1, 12, 1, 2), torch.zeros(1, 12, 1))
    mask = torch.ones(1, 1, dtype=torch.bool)
    with pytest.raises(ValueError, match="needs a model trained with it"):
        goal_gaussians(SSAGCN(ModelConfig(), GraphConfig()), obs, g, 20, obs[:, -1], _flat_scene(obs, mask), mask)
    with pytest.raises(ValueError, match="walkable mask"):
        goal_gaussians(build_model(Config(goal=GoalConfig(grid=4))), obs, g, 20, obs[:, -1], None, mask)
    no_maps = SceneInputs(torch.zeros(1, 0, 1, 1), torch.eye(3)[None], torch.zeros(1, dtype=torch.long), obs, mask)
    with pytest.raises(ValueError, match="no walkable maps"):
        no_maps.walkable_at(torch.zeros(1, 1, 4, 2))
    for bad in (Config(goal=GoalConfig(grid=1)), Config(goal=GoalConfig(grid=4, temperature=0.0)),
                Config(goal=GoalConfig(grid=4, members=0)),
                Config(goal=GoalConfig(grid=4), purposive=PurposiveConfig(samples=20))):
        with pytest.raises(ConfigError):
            validate(bad)
    with pytest.raises(ConfigError, match="unknown sampler stage"):
        stage_config(Config(), 20, kind="nope")
    cfg = stage_config(Config(), 20, ["train.epochs=3"], kind="goal")
    assert cfg.eval.sampler == "goal" and cfg.goal.grid == 24 and cfg.train.epochs == 3
    assert cfg.purposive.samples == 0
    no_mask = tmp_path / "no_mask"
    write_scene(no_mask)
    (no_mask / "walkable.png").unlink()
    with pytest.raises(ValueError, match="needs a walkable mask"):
        SceneBank.from_scenes(["f"], [Scene.from_folder(no_mask)], [0], ModelConfig(), goal=GoalConfig(grid=4))
    walkable = ModelConfig(scene="full", scene_dim=8, scene_encoder="walkable", scene_size=32)
    with pytest.raises(ValueError, match="scene branch reads a walkable mask, and the scene has none"):
        SceneBank.from_scenes(["f"], [Scene.from_folder(no_mask)], [0], walkable)


def test_mirror_batch_reads_the_mask_at_the_true_points(tiny_windows):
    """mirror_batch: trajectories reflected (y -> -y), the cached adjacency still that of the
    reflected positions, and the mask read at reflected points equal to the unreflected lookup
    (on a map that is not symmetric); twice is the identity."""
    from ssagcn.training.goal import mirror_batch
    from ssagcn.models.graph import adjacency

    batch = collate(tiny_windows, [0, 1, 2], 8)
    torch.manual_seed(0)
    to_grid = torch.tensor([[[0.05, 0.01, 0.1], [0.0, 0.06, -0.2], [0.0, 0.0, 1.0]]])
    batch.scene = SceneInputs(torch.zeros(1, 0, 1, 1), to_grid, torch.zeros(3, dtype=torch.long),
                              batch.traj[:, :8].clone(), batch.mask, walkable=torch.rand(1, 2, 16, 16))
    flipped = mirror_batch(batch)
    torch.testing.assert_close(flipped.traj[..., 1], -batch.traj[..., 1], atol=0, rtol=0)
    torch.testing.assert_close(flipped.scene.positions[..., 1], -batch.scene.positions[..., 1], atol=0, rtol=0)
    torch.testing.assert_close(adjacency(flipped.traj[:, :8], batch.mask, GraphConfig()), batch.adj, atol=1e-5, rtol=0)
    points = batch.traj[:, 7, :, None] + torch.randn(3, batch.traj.shape[2], 5, 2)
    reflected = points * torch.tensor([1.0, -1.0])
    torch.testing.assert_close(flipped.scene.walkable_at(reflected), batch.scene.walkable_at(points), atol=1e-6, rtol=0)
    assert not torch.allclose(batch.scene.walkable_at(reflected), batch.scene.walkable_at(points), atol=1e-3)
    twice = mirror_batch(flipped)
    torch.testing.assert_close(twice.traj, batch.traj, atol=0, rtol=0)
    torch.testing.assert_close(twice.scene.world_to_grid, batch.scene.world_to_grid, atol=0, rtol=0)


def test_reverse_batch_plays_the_windows_backwards(tiny_windows):
    """reverse_batch: every agent's steps in reverse order, the adjacency that of the reversed
    observed steps (equal to the cached graph of a window set whose tracks are stored reversed), the
    scene inputs' positions the reversed observed ones; twice is the identity."""
    from ssagcn.training.goal import reverse_batch

    batch = collate(tiny_windows, [0, 1, 2], 8)
    batch.scene = SceneInputs(torch.zeros(1, 0, 1, 1), torch.eye(3)[None], torch.zeros(3, dtype=torch.long),
                              batch.traj[:, :8].clone(), batch.mask, walkable=torch.rand(1, 2, 16, 16))
    back = reverse_batch(batch, 8, GraphConfig())
    n = int(batch.mask[0].sum())
    torch.testing.assert_close(back.traj[0, :, :n], batch.traj[0, :, :n].flip(0), atol=0, rtol=0)
    torch.testing.assert_close(back.traj[0, -1, :n], batch.traj[0, 0, :n], atol=0, rtol=0)
    torch.testing.assert_close(back.scene.positions, back.traj[:, :8], atol=0, rtol=0)
    assert torch.equal(back.mask, batch.mask)
    stored = dataclasses.replace(tiny_windows, traj=tiny_windows.traj[:, ::-1].copy())
    graphs, offsets = build_graphs(stored, 8, GraphConfig())
    stored = dataclasses.replace(stored, graphs=graphs, graph_offsets=offsets)
    torch.testing.assert_close(back.adj, collate(stored, [0, 1, 2], 8).adj, atol=1e-6, rtol=0)
    assert not torch.allclose(back.adj, batch.adj, atol=1e-3)
    twice = reverse_batch(back, 8, GraphConfig())
    torch.testing.assert_close(twice.traj, batch.traj, atol=0, rtol=0)
    torch.testing.assert_close(twice.adj, batch.adj, atol=1e-6, rtol=0)


def _train_tiny_goal(tiny_windows, tiny_scenes, tmp_path, overrides: list[str]) -> tuple[SSAGCN, dict]:
    """A random base SSAGCN saved as ``tmp_path/base.pt`` and a goal stage on it with ``overrides``
    (a stage config of 5 samples, batches of 4, run folder ``tmp_path/run``): the base and the result."""
    torch.manual_seed(0)
    base_cfg = Config(data=DataConfig(scene_root=str(tiny_scenes)), train=TrainConfig(epochs=1, batch_size=4))
    base = SSAGCN(base_cfg.model, base_cfg.graph)
    save_model(base, base_cfg, tmp_path / "base.pt")
    cfg = stage_config(base_cfg, 5, ["train.batch_size=4", "goal.grid=8", *overrides], kind="goal")
    r = train_sampler(tmp_path / "base.pt", TrajectoryDataModule(cfg, tiny_windows, tiny_windows), cfg, tmp_path / "run",
                   progress=False)
    return base, r


def test_stage_trains_only_the_goal_network(tiny_windows, tiny_scenes, tmp_path):
    base, r = _train_tiny_goal(tiny_windows, tiny_scenes, tmp_path,
                               ["train.epochs=2", "goal.members=2", "goal.augment_mirror=true",
                                "goal.augment_reverse=true"])
    assert r["sampler_parameters"] > 0 and r["monitor"] == "val/min_fde" and r["best_epoch"] in (0, 1)
    model, mcfg, meta = load_model(r["model"])
    assert mcfg.eval.sampler == "goal" and GOAL.head(model) is not None and GOAL.head(model).grid == 8
    for k, v in base.state_dict().items():  # the SSAGCN weights are the base model's
        torch.testing.assert_close(model.state_dict()[k], v, atol=0, rtol=0)
    scenes = scene_bank(tiny_windows.files, mcfg)
    m1, _ = evaluate(ModelPredictor(model), tiny_windows, 8, 5, "goal", seed=0, scenes=scenes)
    m2, _ = evaluate(ModelPredictor(model), tiny_windows, 8, 5, "goal", seed=1, scenes=scenes)
    assert m1 == m2  # no random draws
    assert m1["min_fde"] == pytest.approx(meta["best_score"], rel=1e-4)
    batch = collate(tiny_windows, [0, 1], 8, scenes)
    _, samples, _ = ModelPredictor(model).predict(batch, 8, 3, "goal", torch.Generator())  # any K
    assert samples.shape[0] == 3 and torch.isfinite(samples).all()
    with pytest.raises(ValueError, match="walkable mask"):
        ModelPredictor(model).predict(collate(tiny_windows, [0, 1], 8), 8, 5, "goal", torch.Generator())
    # a model that already has a learned sampler is refused as a base
    with pytest.raises(ValueError, match="already has a learned sampler"):
        train_sampler(r["model"], TrajectoryDataModule(mcfg, tiny_windows, tiny_windows), mcfg, tmp_path / "run2",
                   progress=False)


def test_stage_with_weight_averaging_keeps_the_ssagcn_and_exports_the_average(tiny_windows, tiny_scenes, tmp_path):
    """train.ema_decay in the goal stage: the frozen SSAGCN weights come out bit for bit (merge-goal
    needs them equal) and the exported heatmap is the moving average, not the last weights."""
    base, r = _train_tiny_goal(tiny_windows, tiny_scenes, tmp_path,
                               ["train.epochs=1", "train.ema_decay=0.9", "train.lr=0.05"])
    model = load_model(r["model"])[0]
    for k, v in base.state_dict().items():
        torch.testing.assert_close(model.state_dict()[k], v, atol=0, rtol=0)
    best = torch.load(tmp_path / "run" / "checkpoints" / "best.ckpt", weights_only=True)
    average = {k: v for k, v in best["state_dict"].items() if k.startswith("model.sampler_heads.goal.")}
    current = best["current_model_state"]
    assert average
    for k, v in average.items():
        torch.testing.assert_close(model.state_dict()[k[len("model."):]], v, atol=0, rtol=0)
    assert max((v - current[k]).abs().max().item() for k, v in average.items()) > 1e-3


def test_stage_select_last_exports_the_last_epoch(tiny_windows, tiny_scenes, tmp_path):
    """train.select=last in the goal stage: the last epoch is exported, and its val score (the meta's)
    is that of the exported file."""
    _, r = _train_tiny_goal(tiny_windows, tiny_scenes, tmp_path, ["train.epochs=3", "train.select=last", "train.lr=0.05"])
    model, mcfg, meta = load_model(r["model"])
    assert meta["best_epoch"] == 2 and meta["select"] == "last" and meta["fit"] == "train"
    m, _ = evaluate(ModelPredictor(model), tiny_windows, 8, 5, "goal", seed=0,
                    scenes=scene_bank(tiny_windows.files, mcfg))
    assert m["min_fde"] == pytest.approx(meta["best_score"], rel=1e-4)


def _kl(teacher: SSAGCN, student: SSAGCN, batch, T: int = 8) -> float:
    """Mean KL(teacher || student) of the two heatmaps over the real agents of ``batch``."""
    from ssagcn.sampling import goal_logits

    obs = batch.traj[:, :T]
    with torch.no_grad():
        g = student(obs, batch.mask, batch.adj, batch.scene)
        heading = student.to_positions(obs, g.mu)[:, -1] - obs[:, -1]
        t = torch.log_softmax(goal_logits(teacher, obs, g, heading, batch.scene, mask=batch.mask)[0], -1)
        s = torch.log_softmax(goal_logits(student, obs, g, heading, batch.scene, mask=batch.mask)[0], -1)
    return float((t.exp() * (t - s)).sum(-1).mean())


def _first_step(cfg: Config, base: SSAGCN, batch) -> tuple:
    """A goal stage of ``cfg`` started on ``base`` as train_sampler starts it, its loss on ``batch``
    before any update, and the frozen SSAGCN's Gaussians and heading there: (stage, loss, obs, g,
    heading)."""
    import lightning as L
    from ssagcn.training.goal import GoalModule

    L.seed_everything(cfg.train.seed, verbose=False)  # the stage's own start (train_sampler seeds the same way)
    stage = GoalModule(cfg.to_dict())
    stage.model.load_state_dict(base.state_dict(), strict=False)
    obs = batch.traj[:, :8]
    with torch.no_grad():
        loss = stage.training_step(batch, 0)
        g = stage.model(obs, batch.mask, batch.adj, batch.scene)
        heading = stage.model.to_positions(obs, g.mu)[:, -1] - obs[:, -1]
    return stage, loss, obs, g, heading


def test_teacher_of_another_grid_is_read_at_the_students_cells_by_hand():
    """teacher_target with a teacher of grid G and a student of grid 2G - 1 over the same box: the
    student's cell centres are the teacher's and the midpoints between them, so (up to the
    normalisation) the target's log-probabilities are the teacher's at the shared cells and the
    mean of the two or four neighbours' in between; with the same grid it is the teacher's softmax."""
    from ssagcn.training.goal import teacher_target

    torch.manual_seed(0)
    cfg = Config(goal=GoalConfig(grid=4, hidden=4))
    teacher = build_model(cfg)
    features, maps = torch.randn(1, 3, 18), torch.rand(1, 3, 2, 16)
    logp = torch.log_softmax(GOAL.head(teacher)(features, maps)[0], -1).reshape(3, 4, 4)
    torch.testing.assert_close(teacher_target(teacher, features, maps, 4), logp.reshape(3, 16).exp())
    q = teacher_target(teacher, features, maps, 7).log().reshape(3, 7, 7)
    shift = (q[:, ::2, ::2] - logp).mean((1, 2), keepdim=True)
    torch.testing.assert_close(q[:, ::2, ::2], logp + shift, atol=1e-5, rtol=0)
    torch.testing.assert_close(q[:, 1::2, ::2], (logp[:, :-1] + logp[:, 1:]) / 2 + shift, atol=1e-5, rtol=0)
    torch.testing.assert_close(q[:, ::2, 1::2], (logp[:, :, :-1] + logp[:, :, 1:]) / 2 + shift, atol=1e-5, rtol=0)
    corners = (logp[:, :-1, :-1] + logp[:, 1:, :-1] + logp[:, :-1, 1:] + logp[:, 1:, 1:]) / 4
    torch.testing.assert_close(q[:, 1::2, 1::2], corners + shift, atol=1e-5, rtol=0)
    assert torch.allclose(q.exp().sum((1, 2)), torch.ones(3))


def test_distillation_from_a_teacher_of_another_grid(tiny_windows, tiny_scenes, tmp_path):
    """A student of grid 5 learns from a teacher of grid 8: the stage's loss is the cross-entropy
    against the teacher's heatmap, read with the mask at the teacher's own cells, at the student's
    cells (teacher_target), and the trained file keeps its own grid."""
    from ssagcn.sampling import goal_logits
    from ssagcn.sampling.goal import goal_inputs
    from ssagcn.training.goal import teacher_target

    torch.manual_seed(0)
    base_cfg = Config(data=DataConfig(scene_root=str(tiny_scenes)), train=TrainConfig(epochs=1, batch_size=4))
    base = SSAGCN(base_cfg.model, base_cfg.graph)
    save_model(base, base_cfg, tmp_path / "base.pt")
    tcfg = stage_config(base_cfg, 5, ["train.batch_size=4", "goal.grid=8", "goal.hidden=8"], kind="goal")
    teacher = _goal_run(tmp_path / "teacher.pt", base, tcfg, 1, tcfg.train.seed)
    cfg = stage_config(base_cfg, 5, ["train.batch_size=4", "goal.grid=5", "goal.hidden=4", "train.epochs=1",
                                     f"goal.teacher={tmp_path / 'teacher.pt'}"], kind="goal")
    batch = collate(tiny_windows, list(range(len(tiny_windows))), 8, scene_bank(tiny_windows.files, cfg))
    stage, loss, obs, g, heading = _first_step(cfg, base, batch)
    with torch.no_grad():
        features, tmaps = goal_inputs(teacher, obs, g, heading, batch.scene, batch.mask)[:2]
        target = teacher_target(teacher, features, tmaps, 5)
        student = goal_logits(stage.model, obs, g, heading, batch.scene, mask=batch.mask)[0]
    assert target.shape == student.shape == (int(batch.mask.sum()), 25)
    torch.testing.assert_close(loss, -(target * torch.log_softmax(student, -1)).sum(-1).mean(), rtol=1e-5, atol=1e-6)
    r = train_sampler(tmp_path / "base.pt", TrajectoryDataModule(cfg, tiny_windows, tiny_windows), cfg,
                      tmp_path / "run", progress=False)
    model, mcfg, _ = load_model(r["model"])
    assert mcfg.goal.grid == GOAL.head(model).grid == 5


def test_distillation_learns_the_teachers_heatmap(tiny_windows, tiny_scenes, tmp_path):
    """goal.teacher: the stage's loss is the cross-entropy of the student's heatmap against the
    teacher's (an ensemble's mean probability over the same cells; checked on a batch by hand), so
    training takes the narrow student toward the teacher (lower KL than its untrained start) and
    keeps the SSAGCN frozen; a teacher without a goal sampler, over another box, on another SSAGCN
    or beside goal.label_sigma is refused by name."""
    from ssagcn.sampling import goal_logits
    from ssagcn.training.goal import GoalModule

    torch.manual_seed(0)
    base_cfg = Config(data=DataConfig(scene_root=str(tiny_scenes)), train=TrainConfig(epochs=1, batch_size=4))
    base = SSAGCN(base_cfg.model, base_cfg.graph)
    save_model(base, base_cfg, tmp_path / "base.pt")
    tcfg = stage_config(base_cfg, 5, ["train.batch_size=4", "goal.grid=8", "goal.hidden=8", "goal.members=2"],
                        kind="goal")
    teacher = _goal_run(tmp_path / "teacher.pt", base, tcfg, 2, tcfg.train.seed)
    with torch.no_grad():  # a heatmap far from the untrained student's near-Gaussian one
        for member in GOAL.head(teacher).members:
            member.out.weight.mul_(40)
    save_model(teacher, tcfg, tmp_path / "teacher.pt")
    cfg = stage_config(base_cfg, 5, ["train.batch_size=4", "goal.grid=8", "goal.hidden=4", "train.epochs=3",
                                     "train.lr=0.03", f"goal.teacher={tmp_path / 'teacher.pt'}"], kind="goal")
    scenes = scene_bank(tiny_windows.files, cfg)
    batch = collate(tiny_windows, list(range(len(tiny_windows))), 8, scenes)

    start, loss, obs, g, heading = _first_step(cfg, base, batch)
    with torch.no_grad():
        mean_p = torch.stack([torch.softmax(m, -1) for m in goal_logits(teacher, obs, g, heading, batch.scene,
                                                                      per_member=True, mask=batch.mask)[0]]).mean(0)
        student = goal_logits(start.model, obs, g, heading, batch.scene, mask=batch.mask)[0]
    torch.testing.assert_close(loss, -(mean_p * torch.log_softmax(student, -1)).sum(-1).mean(), rtol=1e-5, atol=1e-6)

    r = train_sampler(tmp_path / "base.pt", TrajectoryDataModule(cfg, tiny_windows, tiny_windows), cfg,
                      tmp_path / "run", progress=False)
    model, mcfg, _ = load_model(r["model"])
    assert mcfg.goal.teacher == str(tmp_path / "teacher.pt") and GOAL.head(model).hidden == 4
    for k, v in base.state_dict().items():
        torch.testing.assert_close(model.state_dict()[k], v, atol=0, rtol=0)
    before, after = _kl(teacher, start.model, batch), _kl(teacher, model, batch)
    assert after < 0.7 * before, (before, after)

    plain = tmp_path / "plain.pt"
    save_model(base, base_cfg, plain)
    _goal_run(tmp_path / "box2.pt", base, dataclasses.replace(tcfg, goal=dataclasses.replace(tcfg.goal, box=2.0)), 1, 0)
    for bad, message in ((plain, "has no goal sampler"), (tmp_path / "box2.pt", "goal.box")):
        with pytest.raises(ValueError, match=message):
            GoalModule(dataclasses.replace(cfg, goal=dataclasses.replace(cfg.goal, teacher=str(bad))).to_dict())
    torch.manual_seed(1)
    _goal_run(tmp_path / "elsewhere.pt", SSAGCN(base_cfg.model, base_cfg.graph), tcfg, 1, 0)
    far = stage_config(base_cfg, 5, ["train.batch_size=4", "goal.grid=8", "goal.hidden=4",
                                     f"goal.teacher={tmp_path / 'elsewhere.pt'}"], kind="goal")
    with pytest.raises(ValueError, match="SSAGCN weights differ"):
        train_sampler(tmp_path / "base.pt", TrajectoryDataModule(far, tiny_windows, tiny_windows), far,
                      tmp_path / "run_far", progress=False)
    with pytest.raises(ConfigError, match="two targets"):
        validate(dataclasses.replace(cfg, goal=dataclasses.replace(cfg.goal, label_sigma=1.0)))


def test_goal_iters_sets_the_kmeans_lloyd_iterations(monkeypatch):
    """goal.iters (test-time): goal_gaussians runs the k-means for that many Lloyd iterations; the
    default is 15, and one iteration gives other goals on this heatmap; below 1 is refused."""
    import ssagcn.sampling.goal as goal_module

    model, obs, g, mask, heading, scene = _random_goal_case(refine=2)
    head = GOAL.head(model)
    assert head.cfg.iters == 15
    seen = []
    real = goal_module.weighted_kmeans
    monkeypatch.setattr(goal_module, "weighted_kmeans", lambda *a, **k: seen.append(a[4]) or real(*a, **k))
    with torch.no_grad():
        default = goal_gaussians(model, obs, g, 6, heading, scene, mask)
        head.cfg = dataclasses.replace(head.cfg, iters=1)
        one = goal_gaussians(model, obs, g, 6, heading, scene, mask)
    assert seen == [15, 1]
    assert not torch.allclose(default, one, atol=1e-4)
    with pytest.raises(ConfigError, match=r"goal.iters \(the k-means. Lloyd iterations\) must be >= 1, got 0"):
        validate(Config(goal=GoalConfig(grid=4, iters=0)))


def test_slot_prior_starts_the_learned_goals_apart_on_a_spiral():
    """slot_prior: map s peaks at the cell nearest point s of the sunflower spiral (radius
    SLOT_RADIUS, r_s = R sqrt((s + 1/2) / S)), the S points are distinct, and the bump is a Gaussian
    in z (log ratio of two cells by hand)."""
    from ssagcn.sampling.goal import SLOT_RADIUS, SLOT_WIDTH, slot_prior

    t = torch.linspace(-2.6, 2.6, 27)
    z = torch.stack(torch.meshgrid(t, t, indexing="ij"), -1).reshape(-1, 2)
    prior = slot_prior(z, 6)
    peaks = z[prior.argmax(-1)]
    r = SLOT_RADIUS * torch.sqrt((torch.arange(6) + 0.5) / 6)
    torch.testing.assert_close(peaks.norm(dim=-1), r, atol=0.15, rtol=0)
    assert torch.cdist(peaks, peaks).add(torch.eye(6) * 9).min() > 0.3
    centre0 = r[0] * torch.tensor([1.0, 0.0])  # point 0 lies at angle 0
    width = SLOT_WIDTH * SLOT_RADIUS / math.sqrt(6)
    a, b = 0, 100
    want = (((z[b] - centre0) ** 2).sum() - ((z[a] - centre0) ** 2).sum()) / (2 * width**2)
    torch.testing.assert_close(prior[0, a] - prior[0, b], want, atol=1e-5, rtol=0)


def test_learned_goals_by_hand():
    """learned_goals: a placement map sharp on one cell puts its goal there (the cell's z; the
    world point the same mean), and the goals come largest heatmap mass first (unranked: in their
    maps' order, without world points)."""
    from ssagcn.sampling.goal import learned_goals

    z = torch.tensor([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0]])
    points = 10 * z[None] + 5  # world = 10 z + 5
    p = torch.tensor([[0.1, 0.1, 0.2, 0.6]])
    slot_logits = torch.full((1, 2, 4), -1e4)
    slot_logits[0, 0, 0], slot_logits[0, 1, 3] = 0.0, 0.0  # goal 0 on cell 0, goal 1 on cell 3
    goals, world = learned_goals(p, points, z, slot_logits)
    # cells 0, 1 are nearest goal 0 (mass 0.2), cells 2, 3 goal 1 (mass 0.8): goal 1 comes first
    torch.testing.assert_close(goals, torch.tensor([[[3.0, 0.0], [0.0, 0.0]]]))
    torch.testing.assert_close(world, 10 * goals + 5)
    unranked, no_world = learned_goals(None, points, z, slot_logits, ranked=False)  # the maps' own numbers
    torch.testing.assert_close(unranked, torch.tensor([[[0.0, 0.0], [3.0, 0.0]]]))
    assert no_world is None
    slot_logits[0, 0] = 0.0  # a flat map: its goal is the mean cell
    torch.testing.assert_close(learned_goals(p, points, z, slot_logits)[0][0, 1], torch.tensor([1.5, 0.0]))


def test_kmeans_from_given_centres():
    """weighted_kmeans(init=...): Lloyd from a converged k-means' own centres stays there (a fixed
    point), and from other centres it runs Lloyd from them (one iteration by hand)."""
    gen = torch.Generator().manual_seed(0)
    z = (torch.rand(49, 2, generator=gen) - 0.5) * 5.2
    p = torch.softmax(3 * torch.randn(2, 49, generator=gen), -1)
    F_ = torch.randn(2, 2, 2, generator=gen) * 20
    offset = torch.randn(2, 1, 2, generator=gen) * 30
    points = offset + torch.einsum("aij,qj->aqi", F_, z)
    done = weighted_kmeans(p, points, z, 4, iters=60)
    world = offset + torch.einsum("aij,akj->aki", F_, done)
    torch.testing.assert_close(weighted_kmeans(p, points, z, 4, iters=3, init=(done, world)), done, atol=1e-5, rtol=0)
    start = z[None, :2].expand(2, -1, -1)  # two centres on cells 0 and 1
    one = weighted_kmeans(p, points, z, 2, iters=1, init=(start, offset + torch.einsum("aij,akj->aki", F_, start)))
    for a in range(2):
        near = ((points[a, :, None] - points[a, None, :2]) ** 2).sum(-1).argmin(-1)
        want = torch.stack([(p[a, near == c, None] * z[near == c]).sum(0) / p[a, near == c].sum() for c in (0, 1)])
        mass = torch.stack([p[a, near == c].sum() for c in (0, 1)])
        torch.testing.assert_close(one[a], want[mass.argsort(descending=True)], atol=1e-5, rtol=0)


def test_placement_distortion_by_hand():
    """placement_distortion: 1 for one goal at the heatmap's mean, 0 for a goal on every cell with
    mass, and by hand for two goals on a line (no refinement)."""
    from ssagcn.training.goal import placement_distortion

    t = torch.tensor([0.0, 1.0])
    z = torch.stack(torch.meshgrid(t, t, indexing="ij"), -1).reshape(-1, 2)  # 2 x 2 cells
    points = 3 * z[None]
    p = torch.tensor([[0.5, 0.0, 0.5, 0.0]])  # mass at world (0, 0) and (3, 0)
    mean_map = torch.log(torch.tensor([[[0.5, 1e-9, 0.5, 1e-9]]]))  # one goal at (1.5, 0), the mean
    torch.testing.assert_close(placement_distortion(p, points, z, mean_map, 1), torch.tensor(1.0), atol=1e-6, rtol=0)
    on_cells = torch.full((1, 2, 4), -1e4)
    on_cells[0, 0, 0], on_cells[0, 1, 2] = 0.0, 0.0
    torch.testing.assert_close(placement_distortion(p, points, z, on_cells, 1), torch.tensor(0.0), atol=1e-6, rtol=0)
    # goals at (0, 0) and (1.5, 0): the cell at (3, 0) is 1.5 from its nearest, half the mass; variance 2.25
    half = torch.full((1, 2, 4), -1e4)
    half[0, 0, 0] = 0.0
    half[0, 1, 0], half[0, 1, 2] = 0.0, 0.0
    torch.testing.assert_close(placement_distortion(p, points, z, half, 1), torch.tensor(0.5 * 2.25 / 2.25),
                               atol=1e-6, rtol=0)


def test_a_flat_placement_map_gives_the_heatmaps_mean_goal():
    """The placement maps add the heatmap's logits: with the maps' own part zeroed (no learned
    region, no spiral start) every learned goal is the heatmap's expected goal p @ z."""
    from ssagcn.sampling.goal import goal_inputs, learned_goals

    _, obs, g, mask, heading, scene = _random_goal_case()
    torch.manual_seed(0)
    model = build_model(Config(model=ModelConfig(target="displacement"), goal=GoalConfig(grid=9, hidden=4, slots=3)))
    head = GOAL.head(model)
    with torch.no_grad():
        head.slot_out.weight.zero_()
        head.slot_out.bias.zero_()
        head.slot_prior.zero_()
        features, maps, _, points = goal_inputs(model, obs, g, heading, scene, mask)
        logits, slot_logits = head.forward_all(features, maps)
        p = torch.softmax(logits[0], -1)
        goals = learned_goals(p, points, head.z, slot_logits[0])[0]
    torch.testing.assert_close(goals, (p @ head.z)[:, None].expand(-1, 3, -1), atol=1e-5, rtol=0)


def test_learned_placement_is_the_sampler_and_its_errors():
    """goal.place=learned: the goal sampler's K samples are the network's learned goals in the
    file's goal order (no k-means), the K=1 point is unchanged, K other than goal.slots and
    unsupported settings are refused by name."""
    import ssagcn.sampling.goal as goal_module
    from ssagcn.sampling.goal import goal_inputs, learned_goals, order_goals

    _, obs, g, mask, heading, scene = _random_goal_case()
    torch.manual_seed(0)
    cfg = Config(model=ModelConfig(target="displacement"),
                 goal=GoalConfig(grid=9, hidden=4, slots=5, place="learned", refine=2, order="across"))
    model = build_model(cfg)
    head = GOAL.head(model)
    with torch.no_grad():
        with pytest.MonkeyPatch.context() as mp:
            mp.setattr(goal_module, "weighted_kmeans", lambda *a, **k: pytest.fail("the k-means ran"))
            s = goal_gaussians(model, obs, g, 5, heading, scene, mask)
        features, maps, M, points = goal_inputs(model, obs, g, heading, scene, mask)
        logits, slot_logits = head.forward_all(features, maps)
        learned = learned_goals(torch.softmax(logits[0], -1), points, head.z, slot_logits[0])
        goals = order_goals(learned[0], "across")
        want = g.mu[0][:, mask[0]][None] + torch.einsum("pnij,knj->kpni", M[0][:, mask[0]], goals.permute(1, 0, 2))
        torch.testing.assert_close(s[:, 0][:, :, mask[0]], want, atol=1e-5, rtol=0)
        head.cfg = dataclasses.replace(head.cfg, order="mass")  # the goals ranked by their heatmap mass
        want = g.mu[0][:, mask[0]][None] + torch.einsum("pnij,knj->kpni", M[0][:, mask[0]], learned[0].permute(1, 0, 2))
        torch.testing.assert_close(goal_gaussians(model, obs, g, 5, heading, scene, mask)[:, 0][:, :, mask[0]], want,
                                   atol=1e-5, rtol=0)
        head.cfg = dataclasses.replace(head.cfg, refine=1)  # the ranking reads the coarse heatmap at any refine
        torch.testing.assert_close(goal_gaussians(model, obs, g, 5, heading, scene, mask)[:, 0][:, :, mask[0]], want,
                                   atol=1e-5, rtol=0)
        head.cfg = dataclasses.replace(head.cfg, order="across", refine=2)
        point = goal_module.goal_point(model, obs, g, heading, scene, mask)
        head.cfg = dataclasses.replace(head.cfg, place="kmeans")
        torch.testing.assert_close(goal_module.goal_point(model, obs, g, heading, scene, mask), point)
        assert not torch.allclose(goal_gaussians(model, obs, g, 5, heading, scene, mask), s, atol=1e-3)
        head.cfg = dataclasses.replace(head.cfg, place="learned_lloyd", iters=2)  # Lloyd from the learned goals
        _, p, cells, cz, _ = goal_module.goal_heatmap(model, obs, g, heading, scene, mask)
        lloyd = order_goals(weighted_kmeans(p, cells, cz, 5, 2, init=learned), "across")
        want = g.mu[0][:, mask[0]][None] + torch.einsum("pnij,knj->kpni", M[0][:, mask[0]], lloyd.permute(1, 0, 2))
        torch.testing.assert_close(goal_gaussians(model, obs, g, 5, heading, scene, mask)[:, 0][:, :, mask[0]], want,
                                   atol=1e-5, rtol=0)
        head.cfg = dataclasses.replace(head.cfg, place="learned")
        with pytest.raises(ValueError, match="goal.slots=5 learned goals, not 20"):
            goal_gaussians(model, obs, g, 20, heading, scene, mask)
        with pytest.raises(ValueError, match="not 3"):
            GOAL.check(model, 3)
    for bad, message in ((GoalConfig(grid=4, slots=3, members=2), "one network"),
                         (GoalConfig(grid=4, place="learned"), "needs a heatmap trained with goal.slots"),
                         (GoalConfig(grid=4, slots=3, place="nope"), "goal.place must be one of")):
        with pytest.raises(ConfigError, match=message):
            validate(Config(goal=bad))


def test_stage_with_learned_placement_lowers_the_distortion_and_merge_refuses_it(tiny_windows, tiny_scenes, tmp_path):
    """goal.slots in the stage: the goals of the exported (last) network quantise its heatmap
    better than the goals of its untrained start do (lower placement_distortion on the training
    windows, on the same heatmap); merge-goal refuses such a file."""
    import lightning as L
    from ssagcn.sampling.goal import goal_inputs
    from ssagcn.training.goal import GoalModule, merge_goal_models, placement_distortion

    overrides = ["train.epochs=3", "train.lr=0.03", "train.select=last", "goal.slots=5", "goal.place=learned",
                 "goal.refine=2"]
    base, r = _train_tiny_goal(tiny_windows, tiny_scenes, tmp_path, overrides)
    model, mcfg, _ = load_model(r["model"])
    cfg = stage_config(Config(data=DataConfig(scene_root=str(tiny_scenes)), train=TrainConfig(epochs=1, batch_size=4)),
                       5, ["train.batch_size=4", "goal.grid=8", *overrides], kind="goal")
    L.seed_everything(cfg.train.seed, verbose=False)
    start = GoalModule(cfg.to_dict()).model
    start.load_state_dict(base.state_dict(), strict=False)
    batch = collate(tiny_windows, list(range(len(tiny_windows))), 8, scene_bank(tiny_windows.files, mcfg))
    obs = batch.traj[:, :8]

    def outputs(m):
        with torch.no_grad():
            g = m(obs, batch.mask, batch.adj, batch.scene)
            heading = m.to_positions(obs, g.mu)[:, -1] - obs[:, -1]
            features, maps, _, points = goal_inputs(m, obs, g, heading, batch.scene, batch.mask)
            logits, slot_logits = GOAL.head(m).forward_all(features, maps)
            return torch.softmax(logits[0], -1), points, slot_logits[0]

    p, points, trained = outputs(model)
    untrained = outputs(start)[2]
    z = GOAL.head(model).z
    assert placement_distortion(p, points, z, trained, 2) < 0.8 * placement_distortion(p, points, z, untrained, 2)
    _, samples, _ = ModelPredictor(model).predict(batch, 8, 5, "goal", torch.Generator())
    assert samples.shape[0] == 5 and torch.isfinite(samples).all()
    save_model(model, dataclasses.replace(mcfg, train=dataclasses.replace(mcfg.train, seed=9)), tmp_path / "b.pt")
    with pytest.raises(ValueError, match="places its own goals"):
        merge_goal_models([r["model"], tmp_path / "b.pt"])


def _goal_run(path, base: SSAGCN, cfg: Config, members: int, seed: int) -> SSAGCN:
    """Write a goal-sampler model file: ``base``'s SSAGCN weights and a fresh heatmap of ``members``."""
    cfg = dataclasses.replace(cfg, goal=dataclasses.replace(cfg.goal, members=members),
                              train=dataclasses.replace(cfg.train, seed=seed))
    torch.manual_seed(seed)
    model = build_model(cfg)
    model.load_state_dict(base.state_dict(), strict=False)
    save_model(model, cfg, path, {"best_epoch": seed, "best_score": float(seed), "base_checkpoint": "b.pt",
                                  "command": f"train-sampler seed {seed}", "fit": "train", "select": "best"})
    return model


def test_merge_goal_models_is_the_mean_of_all_heatmaps(tmp_path, capsys):
    """merge_goal_models / `ssagcn merge-goal`: the merged heatmap is the mean probability of every
    member of every run (a 2-member run counts twice), the SSAGCN is unchanged, the sources are
    recorded; runs with other weights, settings or the same seed are refused by name."""
    from ssagcn.cli import main
    from ssagcn.training.goal import merge_goal_models

    cfg = Config(goal=GoalConfig(grid=6, box=2.0, hidden=4))
    base = SSAGCN(cfg.model, cfg.graph)
    runs = [_goal_run(tmp_path / "a.pt", base, cfg, 2, 0), _goal_run(tmp_path / "b.pt", base, cfg, 1, 1)]
    merged, mcfg, meta = merge_goal_models([tmp_path / "a.pt", tmp_path / "b.pt"])
    assert mcfg.goal.members == 3 and len(GOAL.head(merged).members) == 3
    assert [s["members"] for s in meta["merged_from"]] == [2, 1] and meta["best_epoch"] == "0, 1"
    assert meta["fit"] == "train" and meta["select"] == "best"  # equal in all runs (their configs are)
    feats, maps = torch.randn(2, 3, 18), torch.rand(2, 3, 2, 36)
    probs = torch.cat([torch.softmax(GOAL.head(r).member_logits(feats, maps), -1) for r in runs])  # (3, B, N, Q)
    torch.testing.assert_close(GOAL.head(merged)(feats, maps).exp(), probs.mean(0), atol=1e-6, rtol=0)
    for k, v in base.state_dict().items():
        if not k.startswith("goal."):
            torch.testing.assert_close(merged.state_dict()[k], v, atol=0, rtol=0)
    assert main(["merge-goal", "--checkpoint", f"{tmp_path / 'a.pt'},{tmp_path / 'b.pt'}",
                 "--output", str(tmp_path / "m.pt")]) == 0
    loaded, lcfg, lmeta = load_model(tmp_path / "m.pt")
    torch.testing.assert_close(GOAL.head(loaded)(feats, maps), GOAL.head(merged)(feats, maps), atol=0, rtol=0)
    assert "merge-goal" in lmeta["command"] and '"goal_members": 3' in capsys.readouterr().out

    _goal_run(tmp_path / "same_seed.pt", base, cfg, 1, 0)
    with pytest.raises(ValueError, match="share a training seed"):
        merge_goal_models([tmp_path / "a.pt", tmp_path / "same_seed.pt"])
    other = SSAGCN(cfg.model, cfg.graph)  # other SSAGCN weights
    _goal_run(tmp_path / "other.pt", other, cfg, 1, 2)
    with pytest.raises(ValueError, match="other.pt: its SSAGCN weights differ"):
        merge_goal_models([tmp_path / "a.pt", tmp_path / "other.pt"])
    wide = Config(goal=GoalConfig(grid=6, box=3.0, hidden=4))
    _goal_run(tmp_path / "wide.pt", base, wide, 1, 3)
    with pytest.raises(ValueError, match=r"wide.pt: its settings differ .*goal.box"):
        merge_goal_models([tmp_path / "a.pt", tmp_path / "wide.pt"])
    save_model(SSAGCN(ModelConfig(), GraphConfig()), Config(), tmp_path / "plain.pt")
    with pytest.raises(ValueError, match="plain.pt: has no goal sampler"):
        merge_goal_models([tmp_path / "a.pt", tmp_path / "plain.pt"])
    with pytest.raises(ValueError, match="at least two"):
        merge_goal_models([tmp_path / "a.pt"])
    assert main(["merge-goal", "--checkpoint", str(tmp_path / "a.pt"), "--output", str(tmp_path / "x.pt")]) == 2


def test_set_sampler_changes_only_test_time_settings(tmp_path, capsys):
    """`ssagcn set-sampler`: the written model has the new goal.refine / goal.temperature, the same
    weights and meta plus what changed (from -> to); a setting that is not test-time, an invalid
    value or no --set at all is refused."""
    from ssagcn.checkpoints import with_sampler_settings
    from ssagcn.cli import main

    cfg = Config(goal=GoalConfig(grid=6, box=2.0, hidden=4))
    base = SSAGCN(cfg.model, cfg.graph)
    _goal_run(tmp_path / "a.pt", base, cfg, 1, 0)
    assert main(["set-sampler", "--checkpoint", str(tmp_path / "a.pt"), "--set", "goal.refine=3",
                 "--set", "goal.temperature=0.8", "--output", str(tmp_path / "b.pt")]) == 0
    (a, acfg, ameta), (b, bcfg, bmeta) = load_model(tmp_path / "a.pt"), load_model(tmp_path / "b.pt")
    assert (bcfg.goal.refine, bcfg.goal.temperature) == (3, 0.8) and acfg.goal.refine == 1
    assert dataclasses.replace(bcfg.goal, refine=1, temperature=1.0) == acfg.goal and bcfg.model == acfg.model
    for k, v in a.state_dict().items():
        torch.testing.assert_close(b.state_dict()[k], v, atol=0, rtol=0)
    assert bmeta["sampler_settings"]["set"]["goal.refine"] == {"from": 1, "to": 3}
    assert bmeta["best_epoch"] == ameta["best_epoch"] and "set-sampler" in bmeta["command"]
    assert bmeta["sampler_settings"]["source_command"] == ameta.get("command")
    assert '"goal.refine"' in capsys.readouterr().out
    # a key set twice: the last value wins, and "from" is still the file's own value
    _, twice, tmeta = with_sampler_settings(tmp_path / "a.pt", ["goal.order=along", "goal.order=across"])
    assert twice.goal.order == "across" and tmeta["sampler_settings"]["set"]["goal.order"] == {"from": "mass", "to": "across"}
    # eval.samples is the K a stage's val selects on, not one predict or evaluate reads (their
    # --samples is): offered as a test-time setting it changed nothing
    for key in ("goal.box=3.0", "eval.samples=5"):
        with pytest.raises(ConfigError, match="not a test-time setting"):
            with_sampler_settings(tmp_path / "a.pt", [key])
    with pytest.raises(ConfigError, match="goal.refine >= 1"):
        with_sampler_settings(tmp_path / "a.pt", ["goal.refine=0"])
    with pytest.raises(ConfigError, match="at least one"):
        with_sampler_settings(tmp_path / "a.pt", [])
    save_model(SSAGCN(ModelConfig(), GraphConfig()), Config(), tmp_path / "plain.pt")
    with pytest.raises(ConfigError, match="needs a model with a goal sampler"):
        with_sampler_settings(tmp_path / "plain.pt", ["goal.refine=3"])
    assert load_model(tmp_path / "plain.pt")[1].eval.sampler != "halton"
    _, pcfg, _ = with_sampler_settings(tmp_path / "plain.pt", ["eval.sampler=halton"])
    assert pcfg.eval.sampler == "halton"
    for bad, message in (("eval.sampler=nope", "eval.sampler must be one of"), ("eval.sampler=goal", "trained with that sampler")):
        with pytest.raises(ConfigError, match=message):
            with_sampler_settings(tmp_path / "plain.pt", [bad])
    assert main(["set-sampler", "--checkpoint", str(tmp_path / "a.pt"), "--set", "train.lr=1",
                 "--output", str(tmp_path / "c.pt")]) == 2 and not (tmp_path / "c.pt").exists()

# ----------------------------------------------------------------------------- shipped SDD goal sampler

import ssagcn.data.datasets.sdd as sdd  # noqa: E402

GOLDEN_VIDEOS = ("coupa_1", "gates_2", "hyang_3", "quad_2")
#: px: the joint protocol picks one sample number per window by its summed ADE, so a k-means that ends
#: in another local optimum for one agent, as float rounding on another CPU can make it, moves the
#: window's pick (0.0025 px of joint FDE for sdd_goal_fast on an AMD EPYC against the machine that
#: recorded the values); the per-agent and K=1 values stay within 2e-3
GOLDEN_JOINT_TOL = 1e-2
# checkpoints/sdd_goal.pt (sdd.pt + its goal sampler) on GOLDEN_VIDEOS, K=20 (deterministic), pixels;
# K=1 is its eval.point=goal forecast (the Gaussians' means gave 15.1468 / 31.1498)
#: (the heatmap network's channels-last convolutions moved the float rounding: min_fde was 10.2202,
#: joint 7.3387 / 14.0337 on these two videos; on all of SDD val the K=20 FDE moved by 0.0003 px)
#: joint with the file's goal.order=across; it was 7.3291 / 14.0173 with the goals in mass order
#: (K=20 before the k-means' exact ties went to the lower-numbered centre: 6.2381 / 10.2228, joint
#: 7.4418 / 14.3847)
#: (the two-member file of seeds 2 and 3 before the four-member one of 2026-12-17: 14.1184 / 28.4949,
#: K=20 6.2123 / 10.2613, joint 7.3860 / 14.0747)
GOLDEN_GOAL = {"ade": 14.2301, "fde": 28.7071, "min_ade": 6.1775, "min_fde": 10.1483, "joint_ade": 7.4301,
               "joint_fde": 14.2003}


def _sdd_rows() -> np.ndarray:
    """Two tracks of 8 steps (frame step 12) inside coupa_1's image, in pixels."""
    return np.array([[12 * f, p, 300.0 + 8 * f + 40 * p, 400.0 + 2 * f * p] for p in (1, 2) for f in range(8)])


# zoo sdd_goal_rt (a width-16, 16 x 16 heatmap placing its own 20 goals) on GOLDEN_VIDEOS, as GOLDEN_GOAL
GOLDEN_GOAL_RT = {"ade": 14.5754, "fde": 29.4705, "min_ade": 6.7629, "min_fde": 11.437, "joint_ade": 7.6853,
                  "joint_fde": 14.785}


def test_shipped_realtime_goal_model_places_its_own_goals_with_golden_values(tmp_path):
    """zoo sdd_goal_rt: sdd.pt's SSAGCN untouched, one width-16 heatmap on a 16 x 16 grid distilled
    from sdd_goal_fast (a teacher of another grid over the same box), its 20 goals placed by the
    network (no k-means runs), the K=1 toward the expected goal at r = 1; golden values; any K but 20
    is refused by name."""
    import ssagcn.sampling.goal as goal_module

    model, mcfg, _ = load_model("sdd_goal_rt")
    _, tcfg, _ = load_model("sdd_goal_fast")
    base, _, _ = load_model(sdd.SDD_CHECKPOINT)
    assert (mcfg.goal.teacher, mcfg.goal.hidden, mcfg.goal.grid, mcfg.goal.members) == ("sdd_goal_fast", 16, 16, 1)
    assert (mcfg.goal.box, mcfg.goal.classes, mcfg.goal.path) == (tcfg.goal.box, tcfg.goal.classes, tcfg.goal.path)
    assert (mcfg.goal.slots, mcfg.goal.place, mcfg.goal.refine, mcfg.goal.order, mcfg.eval.point) == (
        20, "learned", 1, "across", "goal")
    for k, v in base.state_dict().items():
        torch.testing.assert_close(model.state_dict()[k], v, atol=0, rtol=0)
    files = [f for f in sdd.sdd_files(sdd.DEFAULT_SDD_ROOT, "test") if sdd.video_name(f) in GOLDEN_VIDEOS]
    ws = sdd.load_sdd_windows(files, mcfg.data, mcfg.graph, cache_dir=tmp_path)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(goal_module, "weighted_kmeans", lambda *a, **k: pytest.fail("the k-means ran"))
        metrics, _ = evaluate(ModelPredictor(model, point=mcfg.eval.point), ws, mcfg.data.obs_len, 20, "goal", 0,
                              scenes=sdd.sdd_scene_bank(ws.files, mcfg))
    for key, value in GOLDEN_GOAL_RT.items():
        assert metrics[key] == pytest.approx(value, abs=GOLDEN_JOINT_TOL if key.startswith("joint") else 2e-3), key
    with pytest.raises(ValueError, match="goal.slots=20 learned goals, not 5"):
        GOAL.check(model, 5)


@pytest.mark.skipif(not sdd.SDD_GOAL_CHECKPOINT.is_file(), reason="checkpoints/sdd_goal.pt not shipped")
def test_shipped_goal_checkpoint_golden_values_and_frozen_base(tmp_path):
    model, mcfg, meta = load_model(sdd.SDD_GOAL_CHECKPOINT)
    base, _, _ = load_model(sdd.SDD_CHECKPOINT)
    assert mcfg.eval.sampler == "goal" and mcfg.goal.refine == 3 and mcfg.eval.point == "goal"
    assert mcfg.goal.order == "across"  # chosen on val (docs/experiments.md)
    assert meta["base_checkpoint"].endswith("checkpoints/sdd.pt")
    assert [s["seed"] for s in meta["merged_from"]] == list(sdd.SDD_GOAL_SEEDS) == [0, 1, 2, 3]  # one run per seed
    # trained on the stitched tracks (sdd.SDD_GOAL_TRAIN_SETTINGS), as `ssagcn reproduce --retrain` does
    assert (mcfg.data.sdd_train_stride, mcfg.train.batch_size, mcfg.train.epochs) == (4, 64, 10)
    for k, v in base.state_dict().items():  # the sampler stage did not touch the SSAGCN
        torch.testing.assert_close(model.state_dict()[k], v, atol=0, rtol=0)
    files = [f for f in sdd.sdd_files(sdd.DEFAULT_SDD_ROOT, "test") if sdd.video_name(f) in GOLDEN_VIDEOS]
    ws = sdd.load_sdd_windows(files, mcfg.data, mcfg.graph, cache_dir=tmp_path)
    scenes = sdd.sdd_scene_bank(ws.files, mcfg)
    assert (mcfg.eval.point, mcfg.goal.point) == ("goal", "expected")  # K=1 toward the expected goal
    metrics, _ = evaluate(ModelPredictor(model, point=mcfg.eval.point), ws, mcfg.data.obs_len, 20, "goal", 0,
                          scenes=scenes)
    for key, value in GOLDEN_GOAL.items():
        assert metrics[key] == pytest.approx(value, abs=GOLDEN_JOINT_TOL if key.startswith("joint") else 2e-3), key


# zoo sdd_goal_fast (one width-32 heatmap distilled from sdd_goal) on GOLDEN_VIDEOS, as GOLDEN_GOAL
GOLDEN_GOAL_FAST = {"ade": 14.3551, "fde": 29.0085, "min_ade": 6.3567, "min_fde": 10.4461, "joint_ade": 7.7678,
                    "joint_fde": 15.3065}


def test_shipped_fast_goal_model_is_a_distilled_narrow_heatmap_with_golden_values(tmp_path):
    """zoo sdd_goal_fast: sdd.pt's SSAGCN untouched, one width-32 heatmap trained on sdd_goal's
    heatmap (goal.teacher; the two-member file of that time, four members since 2026-12-17) over the
    same cells, sdd_goal's test-time settings; golden values."""
    model, mcfg, meta = load_model("sdd_goal_fast")
    teacher, tcfg, _ = load_model("sdd_goal")
    base, _, _ = load_model(sdd.SDD_CHECKPOINT)
    assert (mcfg.goal.teacher, mcfg.goal.hidden, mcfg.goal.members) == ("sdd_goal", 32, 1)
    assert all(getattr(mcfg.goal, k) == getattr(tcfg.goal, k) for k in ("grid", "box", "classes", "path", "map_size"))
    assert (mcfg.goal.refine, mcfg.goal.iters, mcfg.goal.order, mcfg.eval.point) == (3, 15, "across", "goal")
    for k, v in base.state_dict().items():
        torch.testing.assert_close(model.state_dict()[k], v, atol=0, rtol=0)
    assert sum(p.numel() for p in GOAL.head(model).parameters()) * 7 < sum(p.numel() for p in GOAL.head(teacher).parameters())
    files = [f for f in sdd.sdd_files(sdd.DEFAULT_SDD_ROOT, "test") if sdd.video_name(f) in GOLDEN_VIDEOS]
    ws = sdd.load_sdd_windows(files, mcfg.data, mcfg.graph, cache_dir=tmp_path)
    metrics, _ = evaluate(ModelPredictor(model, point=mcfg.eval.point), ws, mcfg.data.obs_len, 20, "goal", 0,
                          scenes=sdd.sdd_scene_bank(ws.files, mcfg))
    for key, value in GOLDEN_GOAL_FAST.items():
        assert metrics[key] == pytest.approx(value, abs=GOLDEN_JOINT_TOL if key.startswith("joint") else 2e-3), key


@pytest.mark.skipif(not sdd.SDD_GOAL_CHECKPOINT.is_file(), reason="checkpoints/sdd_goal.pt not shipped")
def test_predict_api_and_streaming_read_the_scene():
    """Predictor and StreamingPredictor on checkpoints/sdd_goal.pt with coupa_1's scene: the same
    goals from both and for every seed; without a scene the goal sampler (and the file's K=1 goal
    forecast) is a clear error, and another sampler with the Gaussians' mean needs none."""
    from ssagcn.inference.predict import Predictor
    from ssagcn.inference.streaming import StreamingPredictor

    scene = sdd.sdd_scene(sdd.DEFAULT_SDD_ROOT, "coupa_1", image=False)
    predictor = Predictor.from_checkpoint(sdd.SDD_GOAL_CHECKPOINT)
    rows = _sdd_rows()
    a = predictor.predict(rows, samples=20, seed=0, scene=scene)
    b = predictor.predict(rows, samples=7, seed=1, scene=scene)
    assert a.sampler == "goal" and a.samples.shape[:2] == (2, 20) and np.isfinite(a.samples).all()
    assert b.samples.shape[:2] == (2, 7)
    with pytest.raises(ValueError, match=r"sampler .goal. reads the scene: pass the scene \(--scene FOLDER with walkable.png"
                                          r".*--sampler scene_halton\) and make a copy whose K=1 forecast is the mean"):
        predictor.predict(rows, samples=20)  # the advice names both parts that read it
    with pytest.raises(ValueError, match=r"K=1 forecast \(eval.point=goal\) reads the scene"):
        predictor.predict(rows, samples=20, sampler="scene_halton")  # its K=1 forecast reads the scene too
    plain = Predictor(predictor.model, dataclasses.replace(predictor.cfg, eval=dataclasses.replace(predictor.cfg.eval,
                                                                                                  point="mean")))
    assert plain.predict(rows, samples=20, sampler="scene_halton").samples.shape[:2] == (2, 20)
    stream = StreamingPredictor(predictor, samples=20, scene=scene)
    for f in range(8):
        out = stream.update(12 * f, rows[rows[:, 0] == 12 * f][:, 1:])
    np.testing.assert_allclose(out.samples, a.samples, atol=1e-4)
    with pytest.raises(ValueError, match="reads the scene: pass scene="):
        StreamingPredictor(predictor, samples=20)


@pytest.mark.skipif(not sdd.SDD_GOAL_CHECKPOINT.is_file(), reason="checkpoints/sdd_goal.pt not shipped")
def test_goal_point_in_the_prediction_api_streaming_and_files(tmp_path):
    """With eval.point=goal the Forecast carries the K=1 goal path beside the Gaussians (point_x,
    point_y in the CSV and JSON rows, "point" in the provenance), the same from streaming and equal
    to the evaluator's K=1 forecast; it needs the scene even without samples."""
    import json

    import pandas as pd

    from ssagcn.inference.predict import Predictor, forecast_scene_bank
    from ssagcn.inference.streaming import StreamingPredictor
    from ssagcn.sampling import point_positions

    model, cfg, meta = load_model(sdd.SDD_GOAL_CHECKPOINT)
    assert cfg.eval.point == "goal"  # as shipped
    predictor = Predictor(model, cfg, meta)
    scene = sdd.sdd_scene(sdd.DEFAULT_SDD_ROOT, "coupa_1", image=False)
    rows = _sdd_rows()
    out = predictor.predict(rows, samples=0, scene=scene)
    plain = Predictor(model, dataclasses.replace(cfg, eval=dataclasses.replace(cfg.eval, point="mean")),
                      meta).predict(rows, samples=0)
    assert plain.point is None and out.point.shape == out.mean.shape == (2, 12, 2)
    np.testing.assert_allclose(out.mean, plain.mean, atol=1e-3)  # px: with a scene it is not re-centred
    assert np.abs(out.point - out.mean).max() > 1e-3
    # the evaluator's K=1 forecast of the same observations
    obs = torch.from_numpy(out.observed.transpose(1, 0, 2).astype(np.float32))[None]
    mask = torch.ones(1, 2, dtype=torch.bool)
    bank = forecast_scene_bank(model, scene)
    with torch.no_grad():
        g = model(obs, mask)
        want = point_positions(model, obs, g, model.to_positions(obs, g.mu), "goal",
                               bank.inputs(np.zeros(1, np.int64), obs, mask), mask)
    np.testing.assert_allclose(out.point, want[0].permute(1, 0, 2).numpy(), atol=2e-3)  # px, float32 at ~400 px
    table = pd.read_csv(out.to_csv(tmp_path / "f.csv"), comment="#")
    np.testing.assert_allclose(table[["point_x", "point_y"]].to_numpy(), out.point.reshape(-1, 2), rtol=1e-6)
    doc = json.loads(out.to_json(tmp_path / "f.json").read_text())
    assert doc["point"] == "goal" and doc["goal_point"] == "expected" and "point_x" in doc["predictions"][0]
    assert "goal_point" not in plain.provenance()  # the Gaussians' mean: no goal to name
    assert "point_x" not in pd.read_csv(plain.to_csv(tmp_path / "p.csv"), comment="#").columns
    with pytest.raises(ValueError, match=r"K=1 forecast \(eval.point=goal\) reads the scene"):
        predictor.predict(rows, samples=0)
    stream = StreamingPredictor(predictor, scene=scene)
    for f in range(8):
        update = stream.update(12 * f, rows[rows[:, 0] == 12 * f][:, 1:])
    np.testing.assert_allclose(update.point, out.point, atol=1e-4)
    with pytest.raises(ValueError, match="reads the scene: pass scene="):
        StreamingPredictor(predictor)


@pytest.mark.skipif(not sdd.SDD_GOAL_CHECKPOINT.is_file(), reason="checkpoints/sdd_goal.pt not shipped")
def test_cli_predict_with_a_scene_folder(tmp_path, capsys):
    from PIL import Image

    from ssagcn.cli import main

    folder = tmp_path / "scene"
    folder.mkdir()
    mask = np.ones((600, 800), np.uint8)
    mask[:, 500:] = 0
    Image.fromarray(mask).save(folder / "walkable.png")
    np.savetxt(folder / "H.txt", np.eye(3))  # the tracks are in pixels
    tracks = tmp_path / "tracks.txt"
    np.savetxt(tracks, _sdd_rows())
    out = tmp_path / "out.json"
    assert main(["predict", "--input", str(tracks), "--checkpoint", str(sdd.SDD_GOAL_CHECKPOINT), "--scene", str(folder),
                 "--output", str(out)]) == 0
    assert out.is_file() and "written to" in capsys.readouterr().err


def test_the_config_names_every_goal_point_and_order_the_sampler_implements():
    """config.GOAL_POINTS / GOAL_ORDERS / GOAL_CLUSTERS (what validation accepts) are exactly what the sampler
    implements (GOAL_POINT; ORDER_AXIS plus "mass"), so no accepted value falls through."""
    from ssagcn.config import GOAL_CLUSTERS, GOAL_ORDERS, GOAL_POINTS
    from ssagcn.sampling.goal import GOAL_POINT, ORDER_AXIS

    assert set(GOAL_POINT) == set(GOAL_POINTS)
    assert set(ORDER_AXIS) | {"mass"} == set(GOAL_ORDERS)
    z = torch.eye(2)
    for cluster in GOAL_CLUSTERS:  # every accepted goal.cluster is one weighted_kmeans implements
        assert weighted_kmeans(torch.full((1, 2), 0.5), z[None], z, 1, cluster=cluster).shape == (1, 1, 2)


def test_a_shipped_scene_by_name(tmp_path, capsys):
    """predict --scene NAME: a scene the model's dataset ships (ETH/UCY: the scene folders; SDD: the
    videos, read with the model's walkable classes), the same as its folder or sdd_scene; an
    existing folder of that name comes first; an unknown name lists the shipped ones (exit 2)."""
    from ssagcn.cli import main
    from ssagcn.config import DEFAULT_SCENE_ROOT
    from ssagcn.data.scenes import Scene, SceneError
    from ssagcn.inference.predict import read_scene
    from ssagcn.zoo import resolve

    _, zcfg, _ = load_model(resolve("zara1_goal"))
    by_name, by_folder = read_scene("crowds_zara01", zcfg), Scene.from_folder(DEFAULT_SCENE_ROOT / "crowds_zara01")
    assert np.array_equal(by_name.mask, by_folder.mask) and np.array_equal(by_name.homography, by_folder.homography)
    _, scfg, _ = load_model(sdd.SDD_GOAL_CHECKPOINT)
    coupa = read_scene("coupa_1", scfg)
    want = sdd.sdd_scene(sdd.DEFAULT_SDD_ROOT, "coupa_1", scfg.data.walkable_classes, image=False)
    assert np.array_equal(coupa.mask, want.mask) and np.array_equal(coupa.classes, want.classes) and coupa.image is None
    with pytest.raises(SceneError, match=r"scene folder not found: zara1; or name one of the model's dataset's scenes: "
                                         r"biwi_eth, .*crowds_zara01"):
        read_scene("zara1", zcfg)
    with pytest.raises(SceneError, match="not found: crowds_zara01x; or name one of the model's dataset's scenes: bookstore_0"):
        read_scene("crowds_zara01x", scfg)
    mine = dataclasses.replace(zcfg, data=dataclasses.replace(zcfg.data, dataset="folder", root=str(tmp_path / "gone"),
                                                              scene_root=str(tmp_path / "gone" / "scenes")))
    with pytest.raises(SceneError, match=r"^scene folder not found: my_scene$"):  # a user's dataset: its folder need not be here
        read_scene("my_scene", mine)
    # a model of a dataset folder names that folder's scenes/<name>/ as predict --scene NAME
    import shutil

    shutil.copytree(DEFAULT_SCENE_ROOT / "crowds_zara01", tmp_path / "gone" / "scenes" / "cam_a")
    np.testing.assert_array_equal(read_scene("cam_a", mine).mask, by_folder.mask)
    with pytest.raises(SceneError, match=r"not found: cam_b; or name one of the model's dataset's scenes: cam_a$"):
        read_scene("cam_b", mine)

    tracks = tmp_path / "tracks.csv"
    tracks.write_text("frame,ped_id,x,y\n" + "".join(f"{10 * f},{p},{1 + 0.5 * f + p},{5 + 0.1 * f * p}\n"
                                                     for f in range(8) for p in (1, 2)))
    outs = []
    for scene in ("crowds_zara01", str(DEFAULT_SCENE_ROOT / "crowds_zara01")):
        outs.append(tmp_path / f"out{len(outs)}.csv")
        assert main(["predict", "--pretrained", "zara1_goal", "--input", str(tracks), "--scene", scene,
                     "--output", str(outs[-1])]) == 0
    assert outs[0].read_text().splitlines()[1:] == outs[1].read_text().splitlines()[1:]
    capsys.readouterr()
    assert main(["predict", "--pretrained", "zara1_goal", "--input", str(tracks), "--scene", "zara1",
                 "--output", str(tmp_path / "no.csv")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "crowds_zara01" in err[0] and not (tmp_path / "no.csv").exists()


@pytest.mark.parametrize("angle,shift", [(0.9, (3.0, -2.0)), (2.5, (-40.0, 15.0))])
def test_agent_frame_goal_model_is_rotation_and_translation_equivariant(angle, shift):
    """An agent-frame SSAGCN with a goal sampler: rotating and translating the tracks and the
    scene's homography alike (the mask is the same image) rotates and translates the forecast (the
    Gaussians' means, the K=1 goal path and the K goals, to 1e-4 m): the heatmap reads heading-frame
    features and the mask at the cells' world points through the homography, and the k-means
    clusters by world distances."""
    from ssagcn.inference.predict import Predictor

    torch.manual_seed(0)
    cfg = Config(model=ModelConfig(frame="agent", target="displacement"),
                 goal=GoalConfig(grid=9, hidden=4, refine=2), eval=dataclasses.replace(Config().eval, point="goal"))
    model = build_model(cfg).eval()
    rng = np.random.default_rng(0)
    mask = (rng.random((60, 80)) > 0.35).astype(np.uint8)
    H = np.diag([0.25, 0.25, 1.0])  # pixels -> metres
    rows = np.array([[10 * f, p, 3 + 0.4 * f * (1 + 0.3 * p), 4 + 0.2 * f * p - p] for f in range(8) for p in (1, 2, 3)])
    c, s_ = np.cos(angle), np.sin(angle)
    A = np.array([[c, -s_, shift[0]], [s_, c, shift[1]], [0.0, 0.0, 1.0]])
    moved = rows.copy()
    moved[:, 2:4] = rows[:, 2:4] @ A[:2, :2].T + A[:2, 2]
    predictor = Predictor(model, cfg)
    a = predictor.predict(rows, samples=6, scene=Scene(H, mask=mask))
    b = predictor.predict(moved, samples=6, scene=Scene(A @ H, mask=mask))
    move = lambda x: x @ A[:2, :2].T + A[:2, 2]  # noqa: E731
    np.testing.assert_allclose(b.mean, move(a.mean), atol=1e-4)
    np.testing.assert_allclose(b.point, move(a.point), atol=1e-4)
    np.testing.assert_allclose(b.samples, move(a.samples), atol=1e-4)
    assert np.abs(a.point - a.mean).max() > 1e-3  # the heatmap moves the K=1 forecast


def _zara_scene_copy(root, name, homography=None, mask=None):
    """A copy of the shipped crowds_zara01 scene folder, with another ``homography`` (3x3) or ``mask`` picture."""
    import shutil

    from ssagcn.config import DEFAULT_SCENE_ROOT

    folder = root / name
    shutil.copytree(DEFAULT_SCENE_ROOT / "crowds_zara01", folder)
    if homography is not None:
        np.savetxt(folder / "H.txt", homography, fmt="%.17g")
    if mask is not None:
        (folder / "walkable.png").unlink()
        mask.save(folder / "walkable.png")
    return folder


def test_a_scene_is_read_in_the_frame_of_its_tracks(tmp_path, caplog):
    """The goal model with crowds_zara01 and a zara1 recording: a homography into UTM (the same
    camera moved by (5e5, 5e6)) with the moved tracks gives the moved forecast to 5 mm, samples and
    the K=1 goal included (the forecast is re-centred, the homography moved by the same centre); a
    palette or grey+alpha copy of the mask reads as the mask; a homography that puts the tracks
    outside the image (another camera's), an inverted one or the identity (the tracks barely move in
    the image) is refused, naming the scene, in predict and in a stream, while a coarse or a wide
    map of the right place is read; an inverted mask gives a note (and
    one logged warning in a stream)."""
    import logging

    from PIL import Image

    from ssagcn.config import DEFAULT_SCENE_ROOT
    from ssagcn.data.scenes import Scene, read_mask
    from ssagcn.inference.predict import Predictor, read_scene
    from ssagcn.inference.streaming import StreamingPredictor
    from ssagcn.io.tracks import read_tracks
    from ssagcn.resources import DATASET_DIR

    pred = Predictor.from_pretrained("zara1_goal")
    rows = read_tracks(DATASET_DIR / "eth_ucy" / "zara1" / "test" / "crowds_zara01.txt").data
    rows = rows[rows[:, 0] <= rows[0, 0] + 190]  # 20 frames
    ok = read_scene("crowds_zara01", pred.cfg)
    base = pred.predict(rows, samples=5, scene=ok)
    assert len(base.ped_ids) > 0 and not base.notes
    shift = np.array([5e5, 5e6])
    moved_rows = rows.copy()
    moved_rows[:, 2:] += shift
    T = np.eye(3)
    T[:2, 2] = shift
    utm = Scene.from_folder(_zara_scene_copy(tmp_path, "utm", homography=T @ ok.homography))
    moved = pred.predict(moved_rows, samples=5, scene=utm)
    for a, b in ((base.mean, moved.mean), (base.samples, moved.samples), (base.point, moved.point)):
        np.testing.assert_allclose(b - shift, a, atol=5e-3)

    grey = np.asarray(Image.open(DEFAULT_SCENE_ROOT / "crowds_zara01" / "walkable.png"))
    palette = Image.fromarray((grey > 0).astype(np.uint8), "P")
    palette.putpalette([255, 255, 255, 0, 0, 0])  # index 0 white, index 1 black: the picture is the inverse
    inverse = _zara_scene_copy(tmp_path, "palette", mask=palette)
    assert np.array_equal(read_mask(inverse / "walkable.png"), grey == 0)
    alpha = Image.fromarray(np.stack([grey, np.full_like(grey, 255)], -1), "LA")
    assert np.array_equal(read_mask(_zara_scene_copy(tmp_path, "la", mask=alpha) / "walkable.png"), grey > 0)

    noted = pred.predict(rows, samples=5, scene=Scene.from_folder(inverse))
    assert any("of the observed positions lie on walkable pixels" in n for n in noted.notes)
    # world to pixels instead of pixels to world: the tracks crawl through the image's corner (and
    # the scene-branch model, which reads no walkable maps, is refused alike)
    inverted = Scene.from_folder(_zara_scene_copy(tmp_path, "inverted_h", homography=np.linalg.inv(ok.homography)))
    for model in (pred, Predictor.from_pretrained("zara1_scene")):
        with pytest.raises(ValueError, match=r"scene inverted_h: the tracks' longer steps \(their 90% quantile\) "
                                             r"move .* of the image's size"):
            model.predict(rows, samples=5, scene=inverted)
    # the identity (pixels as metres): a walker moves under a pixel a step, in the image's corner;
    # refused by both models. A coarse map of the same place (0.5 m a pixel, 1/23 of the image's
    # resolution) moves a walker about one pixel a step too, but spans 70 of its steps: read.
    identity = Scene.from_folder(_zara_scene_copy(tmp_path, "identity_h", homography=np.eye(3)))
    for model in (pred, Predictor.from_pretrained("zara1_scene")):
        with pytest.raises(ValueError, match=r"scene identity_h: the tracks' longer steps \(their 90% quantile\) "
                                             r"move 0\.\d+ px, .* the identity"):
            model.predict(rows, samples=5, scene=identity)
    # people standing (their jitter only, under 0.2 m a step) say nothing of the homography: the
    # shipped scene reads them, and so does the inverted one, whose step test is skipped (before:
    # refused as "probably inverted", 35 of 2,956 real ETH/UCY windows, 2.6 % of SDD's; re-check 9)
    standing = rows.copy()
    first = {p: standing[standing[:, 1] == p][0, 2:] for p in np.unique(standing[:, 1])}
    jitter = np.random.default_rng(0).normal(0, 0.01, (len(standing), 2))
    standing[:, 2:] = np.array([first[p] for p in standing[:, 1]]) + jitter
    assert pred.predict(standing, samples=5, scene=ok).ped_ids.size == base.ped_ids.size
    assert pred.predict(standing, samples=5, scene=inverted).ped_ids.size == base.ped_ids.size
    coarse_mask = Image.fromarray(grey).resize((grey.shape[1] // 23, grey.shape[0] // 23), Image.NEAREST)
    coarse_h = ok.homography @ np.diag([23.0, 23.0, 1.0])  # a coarse pixel is 23 fine ones
    coarse_dir = _zara_scene_copy(tmp_path, "coarse", homography=coarse_h, mask=coarse_mask)
    (coarse_dir / "reference.png").unlink()  # the mask alone: the photograph is of the fine grid
    coarse = Scene.from_folder(coarse_dir)
    assert coarse.size == (31, 25) and pred.predict(rows, samples=5, scene=coarse).ped_ids.size == base.ped_ids.size
    # a wide map (600 x 480 m at 0.2 m a pixel): a walker's step is under 0.2 % of it, but 2.5 px: read
    wide_dir = _zara_scene_copy(tmp_path, "wide", homography=np.array([[0.2, 0, -300], [0, 0.2, -240], [0, 0, 1.0]]),
                                mask=Image.fromarray(np.full((2400, 3000), 255, np.uint8)))
    (wide_dir / "reference.png").unlink()
    assert pred.predict(rows, samples=5, scene=Scene.from_folder(wide_dir)).ped_ids.size == base.ped_ids.size
    far = np.eye(3)
    far[:2, 2] = 100.0  # another camera's: 100 m away
    wrong = Scene.from_folder(_zara_scene_copy(tmp_path, "elsewhere", homography=far @ ok.homography))
    with pytest.raises(ValueError, match=r"scene elsewhere: only 0% of the observed positions fall inside its image"):
        pred.predict(rows, samples=5, scene=wrong)
    frames = sorted(set(rows[:, 0]))
    for scene, fails in ((wrong, True), (Scene.from_folder(inverse), False)):
        sp = StreamingPredictor(pred, samples=20, scene=scene)
        with caplog.at_level(logging.WARNING, logger="ssagcn"):
            caplog.clear()
            for f in frames[:8]:
                det = rows[rows[:, 0] == f][:, 1:]
                if fails and f == frames[7]:
                    with pytest.raises(ValueError, match="fall inside its image"):
                        sp.update(f, det)
                else:
                    sp.update(f, det)
            if not fails:
                assert sum("walkable pixels" in r.getMessage() for r in caplog.records) == 1


def test_an_sdd_model_makes_no_walkable_note_on_its_coarse_masks(caplog):
    """SDD's released masks are coarse (a fact of the data: few annotated tracks walk on some), so,
    as its windows are read without the note, a forecast of an SDD model makes none either (before:
    8.9 % of real SDD windows with their own shipped masks got it; re-check 9): here walkers spread
    over a corner of coupa_1's image, most of them on obstacles."""
    import logging

    from ssagcn.data.scenes import scene_fit
    from ssagcn.inference.predict import Predictor, forecast_scene_bank, read_scene
    from ssagcn.inference.streaming import StreamingPredictor

    pred = Predictor.from_pretrained("sdd_goal_rt")
    scene = read_scene("coupa_1", pred.cfg)
    rng = np.random.default_rng(0)
    w, h = scene.size
    start, vel = rng.uniform([0.72 * w, 0.72 * h], [0.98 * w, 0.98 * h], (30, 2)), rng.normal(0, 8, (30, 2))
    obs = np.stack([start + vel * f for f in range(8)], 1)
    assert scene_fit(forecast_scene_bank(pred.model, scene), obs, 25.0)[1] < 0.5  # an ETH/UCY model would note it
    rows = np.array([[12 * f, p, *(start[p] + vel[p] * f)] for f in range(8) for p in range(30)])
    fc = pred.predict(rows, samples=20, scene=scene)
    assert len(fc.ped_ids) == 30 and not [n for n in fc.notes if "walkable pixels" in n]
    sp = StreamingPredictor(pred, samples=20, scene=scene)
    with caplog.at_level(logging.WARNING, logger="ssagcn"):
        for f in range(8):
            sp.update(12 * f, np.column_stack([np.arange(30), start + vel * f]))
    assert "walkable pixels" not in caplog.text
