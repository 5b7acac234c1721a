"""Every registered sampler through the one interface evaluate, predict and streaming dispatch:
shapes, seeding, what it needs (a trained head, a scene), and config validation."""

import numpy as np
import pytest

from ssagcn import Predictor
from ssagcn import load_model
from ssagcn.config import Config, ConfigError, EvalConfig, validate
from ssagcn.sampling import get_sampler, learned_samplers, list_samplers
from ssagcn.data.datasets.sdd import DEFAULT_SDD_ROOT, sdd_scene

MODEL_FOR = {"purposive": "zara1_purposive", "goal": "sdd_goal"}


def walkers(scale: float) -> np.ndarray:
    return np.array([[f, p, scale * (0.04 * f + p), scale * 0.5 * p] for f in range(0, 80, 10) for p in (1, 2, 3)],
                    dtype=np.float64)


@pytest.mark.parametrize("name", list_samplers())
def test_every_sampler_draws_k_seeded_samples(name):
    spec = get_sampler(name)
    model = MODEL_FOR.get(name, "zara1")
    pred = Predictor.from_pretrained(model)
    k = 20 if name == "purposive" else 6
    scene = sdd_scene(DEFAULT_SDD_ROOT, "coupa_1", image=False) if spec.needs_scene else None
    rows = walkers(25.0 if pred.cfg.data.units == "px" else 1.0)
    if pred.cfg.data.units == "px":
        rows[:, 0] *= 1.2  # SDD frame numbers step 12
    a = pred.predict(rows, samples=k, sampler=name, seed=3, scene=scene)
    b = pred.predict(rows, samples=k, sampler=name, seed=3, scene=scene)
    assert a.samples.shape == (3, k, 12, 2) and np.isfinite(a.samples).all()
    np.testing.assert_array_equal(a.samples, b.samples)
    assert a.sampler == name


@pytest.mark.parametrize("name", [s.name for s in learned_samplers()])
def test_learned_samplers_need_their_head(name):
    plain, cfg, _ = load_model("zara1")
    with pytest.raises(ValueError, match=f"sampler '{name}' needs a model trained with it|purposive sampler"):
        get_sampler(name).check(plain, 20)
    with pytest.raises(ConfigError, match="needs a model trained with that sampler"):
        validate(Config(eval=EvalConfig(sampler=name)))


def test_unknown_sampler_is_refused_at_every_entry():
    with pytest.raises(ValueError, match="unknown sampler 'bogus'"):
        get_sampler("bogus")
    with pytest.raises(ConfigError, match="eval.sampler must be one of"):
        validate(Config(eval=EvalConfig(sampler="bogus")))
    from ssagcn.inference.streaming import StreamingPredictor

    with pytest.raises(ValueError, match="unknown sampler"):  # at construction, not at the 8th update
        StreamingPredictor(Predictor.from_pretrained("zara1"), samples=4, sampler="bogus")


def test_halton_noise_by_hand_and_unchanged_by_use():
    """halton_noise: the first Halton points in bases 2 and 3, (0, 0), (1/2, 1/3), (1/4, 2/3),
    (3/4, 1/9), shifted by one uniform draw per agent (Cranley-Patterson, modulo 1) and mapped
    through the normal quantile; the points are built once per K and no draw changes them."""
    import torch

    from ssagcn.sampling.noise import _halton_points, halton_noise

    points = torch.tensor([[0.0, 0.0], [1 / 2, 1 / 3], [1 / 4, 2 / 3], [3 / 4, 1 / 9]])
    for _ in range(2):  # the second call reads the cached points
        z = halton_noise((4, 2, 3, 5), torch.Generator().manual_seed(7), torch.device("cpu"))
        shift = torch.rand(1, 2, 1, 5, 2, generator=torch.Generator().manual_seed(7))
        u = torch.remainder(points[:, None, None, None] + shift, 1.0).clamp(1e-6, 1 - 1e-6)
        assert z.shape == (4, 2, 3, 5, 2)
        torch.testing.assert_close(z, torch.special.ndtri(u).expand(4, 2, 3, 5, 2), atol=1e-5, rtol=0)
    torch.testing.assert_close(_halton_points(4), points, atol=1e-7, rtol=0)
    torch.testing.assert_close(_halton_points(2), points[:2], atol=1e-7, rtol=0)


def test_radical_inverse_by_hand_and_as_scipy_draws_halton():
    """radical_inverse mirrors i's digits: base 2, i = 6 = 110_2 -> 0.011_2 = 3/8; base 3, i = 5 =
    12_3 -> 0.21_3 = 7/9. The Halton points equal scipy's unscrambled ones to the last bit of float32
    (scipy, the `plot` extra, is no longer imported by sampling: its import cost 1.6 s per command)."""
    import torch

    from ssagcn.sampling.noise import _halton_points, radical_inverse

    assert radical_inverse(7, 2)[6] == 3 / 8 and radical_inverse(6, 3)[5] == pytest.approx(7 / 9, abs=1e-15)
    np.testing.assert_array_equal(radical_inverse(4, 2), [0, 1 / 2, 1 / 4, 3 / 4])
    assert radical_inverse(0, 5).shape == (0,)
    qmc = pytest.importorskip("scipy.stats").qmc
    for k in (1, 20, 1000):
        want = torch.from_numpy(qmc.Halton(d=2, scramble=False).random(k)).float()
        assert torch.equal(_halton_points(k), want), k


def test_halton_points_first_built_in_a_forecast_serve_autograd_later():
    """A forecast runs under torch.inference_mode; the Halton points it caches must stay ordinary
    tensors, or a later training step that multiplies them by a tensor needing gradients fails
    ("Inference tensors cannot be saved for backward")."""
    import torch

    from ssagcn.sampling.noise import _halton_points

    _halton_points.cache_clear()
    with torch.inference_mode():
        inside = _halton_points(7)
    assert not inside.is_inference() and _halton_points(7) is inside
    weight = torch.ones(2, requires_grad=True)
    (inside * weight).sum().backward()
    torch.testing.assert_close(weight.grad, inside.sum(0))


def test_evaluation_predictor_runs_without_autograd_bookkeeping():
    """ModelPredictor.predict runs under torch.inference_mode, as forecast_scene does (the cheaper
    of torch's no-autograd modes, docs/speed.md): what it returns is an inference tensor."""
    import torch

    from ssagcn.config import load_config
    from ssagcn.checkpoints import build_model
    from ssagcn.data.batches import Batch
    from ssagcn.evaluation.predictors import ModelPredictor

    cfg = load_config(split="zara1")
    model = build_model(cfg)
    traj = torch.cumsum(torch.full((1, 20, 3, 2), 0.4), 1)
    batch = Batch(traj=traj, mask=torch.ones(1, 3, dtype=torch.bool), adj=None, index=torch.zeros(1, dtype=torch.long))
    mean, samples, _ = ModelPredictor(model).predict(batch, 8, 20, "scene_halton", torch.Generator().manual_seed(0))
    assert mean.is_inference() and samples.is_inference() and samples.shape == (20, 1, 12, 3, 2)


def test_heading_scale_factors_the_covariance_across_the_heading():
    """heading_scale: M M^T is the covariance, M's second column is perpendicular to the heading
    (its first has a positive component along it), a zero heading takes the x axis, and |rho|
    near 1 stays finite; the rotation case by hand: heading +y, sigma (2, 1), rho 0 gives
    M = [[0, -2], [1, 0]] (along the heading sigma_y, across it sigma_x)."""
    import torch

    from ssagcn.models.ssagcn import Gaussian2D
    from ssagcn.sampling.noise import heading_scale

    gen = torch.Generator().manual_seed(0)
    g = Gaussian2D(torch.randn(2, 3, 4, 2, generator=gen), torch.rand(2, 3, 4, 2, generator=gen) + 0.1,
                   torch.tensor([-0.999999, -0.5, 0.0, 0.999999]).expand(2, 3, 4))
    heading = torch.randn(2, 4, 2, generator=gen)
    heading[1, 2] = 0.0
    M = heading_scale(g, heading)
    L = g.scale_tril()
    torch.testing.assert_close(M @ M.transpose(-1, -2), L @ L.transpose(-1, -2), atol=1e-5, rtol=1e-5)
    e1 = torch.nn.functional.normalize(heading, dim=-1)[:, None]
    e1[1, :, 2] = torch.tensor([1.0, 0.0])
    torch.testing.assert_close((M[..., 1] * e1).sum(-1), torch.zeros(2, 3, 4), atol=1e-5, rtol=0)
    assert ((M[..., 0] * e1).sum(-1) > 0).all() and torch.isfinite(M).all()
    one = Gaussian2D(torch.zeros(1, 1, 1, 2), torch.tensor([2.0, 1.0]).reshape(1, 1, 1, 2), torch.zeros(1, 1, 1))
    torch.testing.assert_close(heading_scale(one, torch.tensor([[[0.0, 3.0]]]))[0, 0, 0],
                               torch.tensor([[0.0, -2.0], [1.0, 0.0]]))


def test_a_sampler_that_draws_another_number_of_samples_is_refused(monkeypatch):
    """A registered sampler that returns 5K draws (or one) when asked for K, or a K=1 forecast of
    the wrong shape, is refused naming it, in predict and in evaluation, instead of being scored as
    best-of-K; a sampler without a usable name is not registered."""
    import torch

    from ssagcn.evaluation.predictors import ModelPredictor
    from ssagcn.data.batches import collate
    from ssagcn.data.datasets import build_dataset
    from ssagcn.sampling import REGISTRY, Sampler, register_sampler, sample_gaussians

    class Greedy(Sampler):
        name, factor = "greedy_test", 5
        has_point = True

        def sample(self, model, obs, g, k, gen, heading, scene, mask):
            return sample_gaussians(g, int(self.factor * k), "scene_halton", gen, heading)

        def point(self, model, obs, g, heading, scene, mask):
            return g.mu[:, :1]  # one future step of 12

    monkeypatch.setitem(REGISTRY, "greedy_test", Greedy())
    pred = Predictor.from_pretrained("zara1")
    with pytest.raises(ValueError, match=r"sampler 'greedy_test' returned samples of shape \(100, 1, 12, 3, 2\); "
                                         r"it must return samples \(K, B, P, N, 2\) for K=20, a torch.Tensor of shape \(20, 1, 12, 3, 2\)"):
        pred.predict(walkers(1.0), samples=20, sampler="greedy_test")
    Greedy.factor = 0.05  # one draw for K=20
    with pytest.raises(ValueError, match=r"returned samples of shape \(1, 1, 12, 3, 2\)"):
        pred.predict(walkers(1.0), samples=20, sampler="greedy_test")
    Greedy.factor = 1
    assert pred.predict(walkers(1.0), samples=20, sampler="greedy_test").samples.shape == (3, 20, 12, 2)
    ds = build_dataset("eth_ucy")
    cfg = ds.model_config(pred.cfg, "zara1")
    ws, _ = ds.windows(cfg, "test")
    batch = collate(ws, [0, 1], 8)
    with pytest.raises(ValueError, match=r"sampler 'greedy_test' returned a K=1 forecast of shape \(2, 1, \d+, 2\)"):
        ModelPredictor(pred.model, point="greedy_test").predict(batch, 8, 20, "greedy_test", torch.Generator())
    for bad in ("", "a b", None):
        nameless = type("Nameless", (Sampler,), {"name": bad})()
        with pytest.raises(ValueError, match="a sampler needs a name of letters, digits"):
            register_sampler(nameless)
    assert "" not in REGISTRY


def test_a_sampler_that_returns_nan_or_inf_is_named(monkeypatch):
    """A registered sampler whose draws or K=1 forecast hold NaN or inf for a real pedestrian (the
    Gaussians finite) is refused naming it, in predict and in evaluation (before: predict blamed the
    model and the positions, evaluate_dataset crashed in statistics.pstdev); a numpy array instead
    of a tensor is named as such; padded agents' values are not read."""
    import torch

    from ssagcn.data.datasets import build_dataset
    from ssagcn.evaluation.benchmark import evaluate_dataset
    from ssagcn.sampling import REGISTRY, Sampler, sample_gaussians

    class Broken(Sampler):
        name, value = "broken_test", float("nan")
        has_point = True

        def sample(self, model, obs, g, k, gen, heading, scene, mask):
            s = sample_gaussians(g, k, "scene_halton", gen, heading)
            s[3, :, 5, int(mask[0].nonzero()[-1, 0])] = self.value  # one draw, one step, the last real agent
            return s

        def point(self, model, obs, g, heading, scene, mask):
            return torch.where(mask[:, None, :, None], g.mu, torch.tensor(float("inf")))  # padded agents: inf

    monkeypatch.setitem(REGISTRY, "broken_test", Broken())
    pred = Predictor.from_pretrained("zara1")
    for value in (float("nan"), float("inf")):
        Broken.value = value
        with pytest.raises(ValueError, match=r"sampler 'broken_test' returned NaN or inf in samples of 1 "
                                             r"pedestrian\(s\) whose Gaussians are finite: the sampler is at fault"):
            pred.predict(walkers(1.0), samples=20, sampler="broken_test")
    with pytest.raises(ValueError, match="sampler 'broken_test' returned NaN or inf in samples of"):
        evaluate_dataset(build_dataset("eth_ucy"), {"m": "zara1"}, ["zara1"], "test", [0], 20, "broken_test")
    Broken.value = 0.0  # finite draws, and a K=1 forecast that is inf for padded agents only: accepted
    from ssagcn.data.batches import collate
    from ssagcn.evaluation.predictors import ModelPredictor

    ds = build_dataset("eth_ucy")
    ws, _ = ds.windows(ds.model_config(pred.cfg, "zara1"), "test")
    sizes = ws.sizes
    pair = [int(np.argmin(sizes)), int(np.argmax(sizes))]  # the smaller window is padded
    batch = collate(ws, pair, 8)
    assert not bool(batch.mask.all())
    point, samples, _ = ModelPredictor(pred.model, point="broken_test").predict(batch, 8, 20, "broken_test",
                                                                                 torch.Generator())
    assert torch.isfinite(point[batch.mask[:, None].expand(-1, point.shape[1], -1)]).all()
    assert not torch.isfinite(point).all() and torch.isfinite(samples).all()

    class Numpy(Sampler):
        name = "numpy_test"

        def sample(self, model, obs, g, k, gen, heading, scene, mask):
            return sample_gaussians(g, k, "scene_halton", gen, heading).numpy()

    monkeypatch.setitem(REGISTRY, "numpy_test", Numpy())
    with pytest.raises(ValueError, match=r"sampler 'numpy_test' returned samples as a ndarray; it must return samples .* a torch.Tensor"):
        pred.predict(walkers(1.0), samples=20, sampler="numpy_test")
