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
