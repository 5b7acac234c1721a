"""The k-means on pooled cells (goal.pool, goal.polish; ssagcn.sampling.goal.pool_cells and
weighted_kmeans): pooling by hand, the pooled k-means is the k-means of the pooled cells, the
polish is Lloyd's algorithm on the cells from there and never raises the distortion, rigid
invariance, and the settings' errors."""

import dataclasses
import math

import pytest
import torch
from hypothesis import example, given, settings
from hypothesis import strategies as st

from ssagcn.config import ConfigError, GoalConfig, _validate_goal
from ssagcn.sampling.goal import pool_cells, weighted_kmeans


def _grid(S: int, extent: float = 2.0) -> torch.Tensor:
    t = torch.linspace(-extent, extent, S, dtype=torch.float64)
    return torch.stack(torch.meshgrid(t, t, indexing="ij"), -1).reshape(-1, 2)


def test_pool_cells_by_hand():
    """A 3 x 3 grid pooled by 2: blocks {0,1,3,4}, {2,5}, {6,7} and {8}; each block's mass and its
    mass-weighted mean point and z; a block without mass takes its cells' plain mean."""
    z = _grid(3)
    points = (10 * z + torch.tensor([5.0, -1.0], dtype=torch.float64))[None]
    p = torch.tensor([[0.1, 0.2, 0.0, 0.3, 0.1, 0.0, 0.05, 0.15, 0.1]], dtype=torch.float64)
    mass, pooled, pz = pool_cells(p, points, z.expand(1, -1, -1), 2)
    torch.testing.assert_close(mass, torch.tensor([[0.7, 0.0, 0.2, 0.1]], dtype=torch.float64))
    first = (0.1 * z[0] + 0.2 * z[1] + 0.3 * z[3] + 0.1 * z[4]) / 0.7
    torch.testing.assert_close(pz[0, 0], first)
    torch.testing.assert_close(pz[0, 1], (z[2] + z[5]) / 2)  # no mass: the plain mean
    torch.testing.assert_close(pz[0, 2], (0.05 * z[6] + 0.15 * z[7]) / 0.2)
    torch.testing.assert_close(pz[0, 3], z[8])
    torch.testing.assert_close(pooled, 10 * pz + torch.tensor([5.0, -1.0], dtype=torch.float64))
    with pytest.raises(ValueError, match="square grid"):
        pool_cells(p[:, :8], points[:, :8], z[:8].expand(1, -1, -1), 2)


def _case(seed: int, S: int = 12, A: int = 3):
    gen = torch.Generator().manual_seed(seed)
    z = _grid(S)
    F_ = torch.randn(A, 2, 2, generator=gen, dtype=torch.float64) * 3
    points = torch.randn(A, 1, 2, generator=gen, dtype=torch.float64) * 10 + torch.einsum("aij,qj->aqi", F_, z)
    p = torch.softmax(3 * torch.randn(A, S * S, generator=gen, dtype=torch.float64), -1)
    return p, points, z, F_


def _distortion(p, points, z, F_, goals) -> torch.Tensor:
    """The expected squared world distance from a cell to its nearest goal, per agent."""
    origin = points[:, :1] - torch.einsum("aij,j->ai", F_, z[0])[:, None]
    world = origin + torch.einsum("aij,akj->aki", F_, goals)
    return (p * ((points[:, :, None] - world[:, None]) ** 2).sum(-1).min(-1).values).sum(-1)


@pytest.mark.parametrize("pool", [2, 3, 5])
def test_the_pooled_kmeans_is_the_kmeans_of_the_pooled_cells_and_the_polish_is_lloyd(pool):
    """polish = 0: the centres of weighted_kmeans run on the pooled cells themselves; polish = n:
    the centres of n Lloyd iterations on the cells started from those."""
    p, points, z, F_ = _case(1)
    mass, pooled, pz = pool_cells(p, points, z.expand(len(p), -1, -1), pool)
    for a in range(len(p)):
        got = weighted_kmeans(p[a : a + 1], points[a : a + 1], z, 4, iters=10, pool=pool)
        torch.testing.assert_close(got, weighted_kmeans(mass[a : a + 1], pooled[a : a + 1], pz[a : a + 1], 4, iters=10),
                                   atol=1e-9, rtol=0)
        origin = points[a, 0] - F_[a] @ z[0]
        start = (got, origin + torch.einsum("ij,akj->aki", F_[a], got))
        want = weighted_kmeans(p[a : a + 1], points[a : a + 1], z, 4, iters=3, init=start)
        torch.testing.assert_close(weighted_kmeans(p[a : a + 1], points[a : a + 1], z, 4, iters=10, pool=pool, polish=3),
                                   want, atol=1e-9, rtol=0)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000), st.sampled_from([2, 3, 4]), st.floats(0.0, 6.3), st.floats(-50.0, 50.0))
@example(275, 2, 0.0, 0.0)  # a tie-bias rise of 3.5e-9 of the distortion (failed the former 1e-9 absolute check)
def test_the_polish_never_raises_the_distortion_and_the_goals_are_rigid_invariant(seed, pool, angle, shift):
    """Each polish iteration is a Lloyd step on the cells, so the distortion after it is no higher
    than before, but for the tie bias (KMEANS_TIE_BIAS): it sends a cell all but tied between two
    centres to the lower-numbered one, which can be farther by a hair (seed 275, pool 2: a rise of
    1.9e-8 on 5.46, 3.5e-9 of it), so the check allows 1e-6 of the distortion; rotating and
    translating the world points leaves the pooled goals' z unchanged."""
    p, points, z, F_ = _case(seed)
    d = [_distortion(p, points, z, F_, weighted_kmeans(p, points, z, 5, iters=8, pool=pool, polish=n)) for n in range(4)]
    for before, after in zip(d, d[1:]):
        assert (after <= before * (1 + 1e-6)).all()
    R = torch.tensor([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]], dtype=torch.float64)
    torch.testing.assert_close(weighted_kmeans(p, points @ R.T + shift, z, 5, iters=8, pool=pool, polish=2),
                               weighted_kmeans(p, points, z, 5, iters=8, pool=pool, polish=2), atol=1e-6, rtol=0)


def test_pool_settings_errors():
    ok = GoalConfig(grid=6, pool=3, polish=2)
    _validate_goal(ok)
    for bad, message in ((dataclasses.replace(ok, pool=1), "applies only to pooled cells"),
                         (dataclasses.replace(ok, pool=0, polish=0), "goal.pool must be >= 1"),
                         (dataclasses.replace(ok, polish=-1), "goal.polish >= 0"),
                         (dataclasses.replace(ok, cluster="median"), "does not pool")):
        with pytest.raises(ConfigError, match=message):
            _validate_goal(bad)
    p, points, z, _ = _case(0)
    with pytest.raises(ValueError, match="pooling needs"):
        weighted_kmeans(p, points, z, 3, cluster="median", pool=2)
    with pytest.raises(ValueError, match="goal.pool=5 leaves 9 pooled cells of the 144, fewer than the 10 goals"):
        weighted_kmeans(p, points, z, 10, pool=5)  # a 12 x 12 grid in blocks of 5: 3 x 3
    assert weighted_kmeans(p, points, z, 9, pool=5).shape == (3, 9, 2)
