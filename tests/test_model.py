"""Model, loss, sampling and metrics: shapes, constraints, invariances, hand-checked values."""


import pytest
import torch

from ssagcn.config import GraphConfig, ModelConfig
from ssagcn.evaluation.metrics import MetricAccumulator, gaussian_nll, scene_nll
from ssagcn.models.ssagcn import SSAGCN, Gaussian2D, count_parameters
from ssagcn.sampling import SAMPLERS, sample_gaussians


def _scene(B=3, N=5, T=8, seed=0):
    g = torch.Generator().manual_seed(seed)
    start = torch.randn(B, 1, N, 2, generator=g) * 3
    vel = torch.randn(B, 1, N, 2, generator=g) * 0.4
    steps = torch.arange(T, dtype=torch.float32)[None, :, None, None]
    return start + steps * vel + 0.02 * torch.randn(B, T, N, 2, generator=g)


def _model(seed=0, **kw):
    torch.manual_seed(seed)
    return SSAGCN(ModelConfig(**kw), GraphConfig()).eval()


def test_parameter_count_paper_layout():
    # hidden 5, 6 TCN layers with (3, 1) kernels: embedding 15 + graph block 132 + TCN 2,525
    assert count_parameters(_model()) == 2672
    # Social-STGCNN's (3, 3) TCN kernels over (channel, pedestrian) give the paper's size class
    assert count_parameters(_model(tcn_node_kernel=3)) == 7568


def test_output_shapes_and_constraints():
    model = _model()
    obs = _scene()
    mask = torch.ones(3, 5, dtype=torch.bool)
    # drive the raw outputs to extremes: sigmas stay positive, |rho| < 1
    with torch.no_grad():
        for p in model.head.out.parameters():
            p.mul_(1e3)
    g = model(obs, mask)
    assert g.mu.shape == (3, 12, 5, 2) and g.sigma.shape == (3, 12, 5, 2) and g.rho.shape == (3, 12, 5)
    assert (g.sigma > 0).all() and (g.rho.abs() < 1).all()
    assert torch.isfinite(gaussian_nll(g, torch.zeros_like(g.mu))).all()


def test_permutation_equivariance():
    model = _model()
    obs = _scene(B=2, N=6)
    mask = torch.ones(2, 6, dtype=torch.bool)
    perm = torch.tensor([3, 0, 5, 1, 4, 2])
    g = model(obs, mask)
    gp = model(obs[:, :, perm], mask)
    torch.testing.assert_close(gp.mu, g.mu[:, :, perm], atol=1e-5, rtol=1e-5)
    torch.testing.assert_close(gp.sigma, g.sigma[:, :, perm], atol=1e-5, rtol=1e-5)


def test_translation_invariance_of_relative_prediction():
    model = _model()
    obs = _scene()
    mask = torch.ones(3, 5, dtype=torch.bool)
    g1 = model(obs, mask)
    g2 = model(obs + torch.tensor([100.0, -40.0]), mask)
    torch.testing.assert_close(g1.mu, g2.mu, atol=1e-4, rtol=1e-4)


def test_padding_does_not_change_real_agents():
    model = _model()
    obs = _scene(B=1, N=4)
    padded = torch.cat([obs, torch.randn(1, 8, 3, 2) * 50], dim=2)
    mask = torch.tensor([[True] * 4 + [False] * 3])
    g = model(obs, torch.ones(1, 4, dtype=torch.bool))
    gp = model(padded, mask)
    torch.testing.assert_close(gp.mu[:, :, :4], g.mu, atol=1e-5, rtol=1e-5)


def test_nll_matches_torch_multivariate_normal():
    gen = torch.Generator().manual_seed(1)
    mu = torch.randn(2, 12, 4, 2, generator=gen, dtype=torch.float64)
    sigma = torch.rand(2, 12, 4, 2, generator=gen, dtype=torch.float64) + 0.1
    rho = torch.rand(2, 12, 4, generator=gen, dtype=torch.float64) * 1.8 - 0.9
    x = torch.randn(2, 12, 4, 2, generator=gen, dtype=torch.float64)
    g = Gaussian2D(mu, sigma, rho)
    ref = -torch.distributions.MultivariateNormal(mu, scale_tril=g.scale_tril()).log_prob(x)
    torch.testing.assert_close(gaussian_nll(g, x), ref)


def test_nll_finite_for_standing_and_identical_pedestrians():
    # standing pedestrians: zero displacement everywhere; two agents at the same point
    obs = torch.zeros(1, 8, 2, 2)
    model = _model()
    mask = torch.ones(1, 2, dtype=torch.bool)
    g = model(obs, mask)
    loss = scene_nll(g, model.targets(obs, torch.zeros(1, 12, 2, 2)), mask)
    assert torch.isfinite(loss).all()
    loss.sum().backward()
    assert all(torch.isfinite(p.grad).all() for p in model.parameters() if p.grad is not None)


def test_to_positions_and_targets_round_trip():
    obs = _scene(B=2, N=3)
    fut = _scene(B=2, N=3, T=12, seed=4)
    for target in ("displacement", "offset"):
        model = _model(target=target)
        torch.testing.assert_close(model.to_positions(obs, model.targets(obs, fut)), fut, atol=1e-5, rtol=1e-5)


@pytest.mark.parametrize("sampler", sorted(SAMPLERS))
def test_samplers_reproduce_the_predicted_marginals(sampler):
    B, P, N = 40, 3, 5
    gen = torch.Generator().manual_seed(0)
    mu = torch.randn(B, P, N, 2, generator=gen, dtype=torch.float64)
    sigma = torch.rand(B, P, N, 2, generator=gen, dtype=torch.float64) + 0.5
    rho = torch.rand(B, P, N, generator=gen, dtype=torch.float64) * 1.6 - 0.8
    g = Gaussian2D(mu, sigma, rho)
    s = sample_gaussians(g, 400, sampler, torch.Generator().manual_seed(1))
    assert s.shape == (400, B, P, N, 2)
    z = s - mu  # pool over agents after whitening
    L = g.scale_tril()
    w = torch.linalg.solve_triangular(L, z.unsqueeze(-1), upper=False).squeeze(-1)
    assert abs(float(w.mean())) < 0.05
    assert abs(float(w.std()) - 1) < 0.05
    seeded = sample_gaussians(g, 400, sampler, torch.Generator().manual_seed(1))
    torch.testing.assert_close(seeded, s)


def test_shared_sampler_reuses_noise_over_steps():
    mu = torch.zeros(1, 12, 2, 2)
    g = Gaussian2D(mu, torch.ones(1, 12, 2, 2), torch.zeros(1, 12, 2))
    s = sample_gaussians(g, 5, "shared", torch.Generator().manual_seed(0))
    assert torch.equal(s[:, :, 0], s[:, :, 7])
    s = sample_gaussians(g, 5, "independent", torch.Generator().manual_seed(0))
    assert not torch.equal(s[:, :, 0], s[:, :, 7])


def test_metrics_hand_computed():
    # one window, two agents, P=2 steps; K=2 samples
    fut = torch.zeros(1, 2, 2, 2)
    mean = torch.zeros(1, 2, 2, 2)
    mean[0, :, 0, 0] = 1.0  # agent 0 off by 1 at both steps
    samples = torch.zeros(2, 1, 2, 2, 2)
    samples[0, 0, :, 0, 0] = 3.0  # sample 0: agent 0 err 3, agent 1 err 0
    samples[1, 0, :, 1, 1] = 2.0  # sample 1: agent 0 err 0, agent 1 err 2
    samples[1, 0, 1, 1, 1] = 4.0  # agent 1 err 2 then 4 -> ADE 3, FDE 4
    acc = MetricAccumulator()
    acc.update(mean, samples, fut, torch.ones(1, 2, dtype=torch.bool))
    m = acc.compute()
    assert m["ade"] == pytest.approx(0.5) and m["fde"] == pytest.approx(0.5)
    assert m["min_ade"] == pytest.approx(0.0) and m["min_fde"] == pytest.approx(0.0)
    # scene ADE: sample 0 = (3 + 0)/2 = 1.5, sample 1 = (0 + 3)/2 = 1.5 -> tie -> first (sample 0)
    assert m["joint_ade"] == pytest.approx(1.5) and m["joint_fde"] == pytest.approx(1.5)


def test_joint_never_better_than_per_agent():
    gen = torch.Generator().manual_seed(3)
    fut = torch.randn(4, 12, 6, 2, generator=gen)
    samples = fut + torch.randn(20, 4, 12, 6, 2, generator=gen)
    mask = torch.rand(4, 6, generator=gen) > 0.3
    mask[:, 0] = True
    acc = MetricAccumulator()
    acc.update(fut, samples, fut, mask)
    m = acc.compute()
    assert m["min_ade"] <= m["joint_ade"] and m["min_fde"] <= m["joint_fde"]
    assert m["ade"] == 0.0


def test_heading_frame_factor_is_exact_for_extreme_correlation():
    from ssagcn.sampling import heading_scale

    gen = torch.Generator().manual_seed(5)
    mu = torch.randn(4, 12, 6, 2, generator=gen)
    sigma = torch.rand(4, 12, 6, 2, generator=gen) * 2 + 1e-3
    rho = torch.full((4, 12, 6), 0.999)
    rho[:, :, ::2] = -0.999
    g = Gaussian2D(mu, sigma, rho)
    heading = torch.randn(4, 6, 2, generator=gen)
    M = heading_scale(g, heading)
    L = g.scale_tril()
    torch.testing.assert_close(M @ M.transpose(-1, -2), L @ L.transpose(-1, -2), atol=1e-4, rtol=1e-4)
    # the second noise coordinate moves the agent only across its heading
    e1 = heading / heading.norm(dim=-1, keepdim=True)
    along = M[..., 0, 1] * e1[:, None, :, 0] + M[..., 1, 1] * e1[:, None, :, 1]
    assert along.abs().max() < 1e-5


def test_sigma_max_caps_sigma_for_inputs_far_outside_training():
    """model.sigma_max (data units) bounds sigma, e.g. for SDD annotation jumps of hundreds of pixels."""
    torch.manual_seed(0)
    obs = torch.cumsum(torch.randn(1, 8, 3, 2), 1)
    obs[:, 4:] += 1e4  # a jump far beyond any training displacement
    mask = torch.ones(1, 3, dtype=torch.bool)
    free = SSAGCN(ModelConfig(sigma_min=0.01), GraphConfig())
    capped = SSAGCN(ModelConfig(sigma_min=0.01, sigma_max=2.0), GraphConfig())
    capped.load_state_dict(free.state_dict())
    s_free, s_cap = free(obs, mask).sigma, capped(obs, mask).sigma
    assert s_free.max() > 2.01
    assert s_cap.max() <= 2.0 + 0.01 + 1e-6
    torch.testing.assert_close(s_cap, torch.minimum(s_free - 0.01, torch.tensor(2.0)) + 0.01)


def _rotation(angle: float) -> torch.Tensor:
    c, s = torch.cos(torch.tensor(angle, dtype=torch.float64)), torch.sin(torch.tensor(angle, dtype=torch.float64))
    return torch.stack([torch.stack([c, -s]), torch.stack([s, c])])


def test_to_world_by_hand():
    """A Gaussian along e1 = (1, 0) is unchanged; in a frame turned by +90 degrees its mean (1, 0)
    becomes (0, 1), sigma (2, 1) becomes (1, 2) and rho changes sign."""
    from ssagcn.models.ssagcn import to_world

    g = Gaussian2D(torch.tensor([[[[1.0, 0.0]]]]), torch.tensor([[[[2.0, 1.0]]]]), torch.tensor([[[0.5]]]))
    same = to_world(g, torch.eye(2)[None, None])
    torch.testing.assert_close(same.mu, g.mu)
    torch.testing.assert_close(same.sigma, g.sigma)
    torch.testing.assert_close(same.rho, g.rho)
    turned = to_world(g, _rotation(torch.pi / 2).float()[None, None])
    torch.testing.assert_close(turned.mu, torch.tensor([[[[0.0, 1.0]]]]), atol=1e-6, rtol=0)
    torch.testing.assert_close(turned.sigma, torch.tensor([[[[1.0, 2.0]]]]), atol=1e-6, rtol=0)
    torch.testing.assert_close(turned.rho, torch.tensor([[[-0.5]]]), atol=1e-6, rtol=0)


@pytest.mark.parametrize("target", ["offset", "displacement"])
@pytest.mark.parametrize("angle, shift", [(0.7, (3.0, -2.0)), (2.9, (-40.0, 15.5)), (-1.6, (0.0, 0.0))])
def test_agent_frame_model_is_rotation_and_translation_equivariant(target, angle, shift):
    """model.frame=agent: rotating a scene by any angle and translating it gives the rotated and
    translated forecast (mean positions to 1e-4 m, covariances R Sigma R^T), exactly by construction
    (no augmentation); the adjacency only reads distances, speeds and dot products."""
    torch.manual_seed(0)
    model = SSAGCN(ModelConfig(frame="agent", target=target), GraphConfig()).double().eval()
    obs = _scene().double()
    mask = torch.ones(3, 5, dtype=torch.bool)
    R, t = _rotation(angle), torch.tensor(shift, dtype=torch.float64)
    moved = obs @ R.T + t
    with torch.no_grad():
        g, h = model(obs, mask), model(moved, mask)
    pos_g, pos_h = model.to_positions(obs, g.mu), model.to_positions(moved, h.mu)
    torch.testing.assert_close(pos_h, pos_g @ R.T + t, atol=1e-4, rtol=0)
    cov = lambda x: x.scale_tril() @ x.scale_tril().transpose(-1, -2)  # noqa: E731
    torch.testing.assert_close(cov(h), R @ cov(g) @ R.T, atol=1e-6, rtol=1e-6)


def test_world_frame_model_is_not_rotation_equivariant():
    """The paper's world-frame model reads raw displacements: a rotated scene does not give the
    rotated forecast (which is why model.frame=agent exists)."""
    model = _model().double()
    obs = _scene().double()
    mask = torch.ones(3, 5, dtype=torch.bool)
    R = _rotation(1.0)
    with torch.no_grad():
        g, h = model(obs, mask), model(obs @ R.T, mask)
    assert (h.mu - g.mu @ R.T).abs().max() > 1e-3
