"""Online forecasting (ssagcn.inference.streaming) against the offline prediction API."""

import numpy as np
import pytest
import torch

from ssagcn.checkpoints import save_model
from ssagcn.config import CONFIG_DIR, EvalConfig, load_config
from ssagcn.models.ssagcn import SSAGCN
from ssagcn.inference.predict import Predictor
from ssagcn.inference.streaming import StreamingPredictor


@pytest.fixture(scope="module")
def predictor(tmp_path_factory):
    torch.manual_seed(1)
    cfg = load_config(CONFIG_DIR / "zara1.yaml")
    path = tmp_path_factory.mktemp("m") / "m.pt"
    save_model(SSAGCN(cfg.model, cfg.graph), cfg, path)
    return Predictor.from_checkpoint(path)


def scene(n_frames: int = 14, seed: int = 0) -> dict[int, np.ndarray]:
    """frame -> (n, 3) detections ``id, x, y``; ids 1-4 walk throughout, 5 enters at frame 4,
    6 leaves after frame 9 (ids are listed in a shuffled order)."""
    rng = np.random.default_rng(seed)
    start, vel = rng.uniform(0, 10, (7, 2)), rng.normal(0, 0.5, (7, 2))
    out = {}
    for f in range(n_frames):
        ids = [i for i in range(1, 7) if not (i == 5 and f < 4) and not (i == 6 and f > 9)]
        ids = rng.permutation(ids)
        out[f] = np.array([[i, *(start[i] + vel[i] * f + rng.normal(0, 0.02, 2))] for i in ids])
    return out


def rows(frames: dict[int, np.ndarray], keep: range) -> np.ndarray:
    return np.concatenate([np.column_stack([np.full(len(frames[f]), f), frames[f]]) for f in keep])


def test_stream_equals_offline_prediction_on_the_last_8_frames(predictor):
    frames = scene()
    sp = StreamingPredictor(predictor, capacity=2)  # also exercises growing the buffers
    for f, det in frames.items():
        out = sp.update(f, det)
        if f < 7:
            assert len(out.ids) == 0
            continue
        ref = predictor.predict(rows(frames, range(max(0, f - 7), f + 1)), samples=0)
        order = np.argsort(out.ids)
        np.testing.assert_array_equal(out.ids[order], ref.ped_ids)
        np.testing.assert_allclose(out.mean[order], ref.mean, atol=1e-5)
        np.testing.assert_allclose(out.sigma[order], ref.sigma, atol=1e-5)
        np.testing.assert_allclose(out.rho[order], ref.rho, atol=1e-5)
        assert out.samples is None
        np.testing.assert_array_equal(out.ids, [i for i in frames[f][:, 0] if i in ref.ped_ids])  # detection order
    assert 5.0 in out.ids and 6.0 not in sp.active_ids


def test_vanished_tracks_are_dropped(predictor):
    frames = scene()
    sp = StreamingPredictor(predictor)  # max_missing=0
    for f in range(9):
        sp.update(f, frames[f])
    sp.update(9, frames[9][frames[9][:, 0] != 2])  # track 2 missed once
    assert 2.0 not in sp.active_ids
    for f in range(10, 14):
        out = sp.update(f, frames[f])
    assert 2.0 in sp.active_ids and 2.0 not in out.ids  # restarted with an empty history
    assert sp.update(14, np.zeros((0, 3))).ids.size == 0 and sp.active_ids.size == 0


def test_missed_updates_are_interpolated_within_max_missing(predictor):
    frames = scene()
    frames[9] = frames[9][frames[9][:, 0] != 3]
    sp = StreamingPredictor(predictor, max_missing=1)
    for f in range(10):
        out = sp.update(f, frames[f])
        if f == 9:
            assert 3.0 in sp.active_ids and 3.0 not in out.ids
    out = sp.update(10, frames[10])
    ref = predictor.predict(rows(frames, range(3, 11)), samples=0, fill_gaps=True)
    order = np.argsort(out.ids)
    np.testing.assert_array_equal(out.ids[order], ref.ped_ids)
    np.testing.assert_allclose(out.mean[order], ref.mean, atol=1e-5)
    frames[11] = frames[11][frames[11][:, 0] != 1]
    frames[12] = frames[12][frames[12][:, 0] != 1]
    sp.update(11, frames[11])
    sp.update(12, frames[12])
    assert 1.0 not in sp.active_ids  # missed twice > max_missing


def test_the_frames_say_when_updates_were_missed(predictor):
    """An update whose frame comes k steps after the last (frames 0, 10, ..., 60, then 90) counts
    k - 1 missed updates: the same forecasts as a stream that was given those updates empty (the
    tracks interpolated within max_missing, restarted beyond it), not a forecast from a history
    squeezed into consecutive steps. A frame a fraction of a step off is refused, the state kept;
    frame_step= says the step where the first two updates are not one step apart."""
    frames = scene()
    for max_missing, forecast in ((2, True), (1, False)):
        gappy, filled = StreamingPredictor(predictor, max_missing=max_missing), StreamingPredictor(predictor, max_missing=max_missing)
        for f in range(7):
            gappy.update(10 * f, frames[f])
            filled.update(10 * f, frames[f])
        filled.update(70, np.zeros((0, 3)))
        filled.update(80, np.zeros((0, 3)))
        a, b = gappy.update(90, frames[9]), filled.update(90, frames[9])
        np.testing.assert_array_equal(a.ids, b.ids)
        np.testing.assert_allclose(a.mean, b.mean, atol=0)
        assert (len(a.ids) > 0) == forecast
    before = gappy.active_ids.copy()
    with pytest.raises(ValueError, match=r"frame 105 comes 1.5 model steps of 10 frame units after frame 90.*"
                                         r"10 is a step learned from the updates so far; give frame_step="):
        gappy.update(105, frames[10])
    np.testing.assert_array_equal(gappy.active_ids, before)
    gappy.update(100, frames[10])
    told = StreamingPredictor(predictor, frame_step=10)
    told.update(0, frames[0])
    told.update(20, frames[2])  # one missed update, not a step of 20
    told.update(30, frames[3])
    with pytest.raises(ValueError, match=r"10 is the step given as frame_step=$"):  # no advice to give what was given
        told.update(45, frames[4])
    with pytest.raises(ValueError, match="frame_step must be a finite number > 0"):
        StreamingPredictor(predictor, frame_step=0)


def test_an_update_missed_at_start_up_is_found_and_a_jittery_step_is_averaged(predictor):
    """Without frame_step=, the step is learned: frames 0 and 20 (10 missed), then 30: the first two
    were two steps apart, so the step is 10 and the stream goes on (before: 20 was kept and every
    later update refused until reset()); the forecasts are those of a stream given frame_step=10
    (the first update's positions forgotten, as one missed update forgets them with max_missing=0).
    A clock of 0.4 s +- 30 ms: the learned step is the mean step since the first update (before:
    the first difference, 0.378 s here, kept for good), so the forecast's frames are on time."""
    frames = scene()
    learned, told = StreamingPredictor(predictor), StreamingPredictor(predictor, frame_step=10)
    for f in (0, 2, *range(3, 12)):
        a, b = learned.update(10 * f, frames[f]), told.update(10 * f, frames[f])
        np.testing.assert_array_equal(a.ids, b.ids)
        np.testing.assert_array_equal(a.mean, b.mean)
    assert len(a.ids) > 0 and a.frame_step == 10.0
    np.testing.assert_array_equal(a.frames, 110 + 10 * np.arange(1, 13))
    rng = np.random.default_rng(0)
    times = 0.4 * np.arange(12) + rng.uniform(-0.03, 0.03, 12)
    jittery = StreamingPredictor(predictor)
    for t, f in zip(times, range(12)):
        out = jittery.update(t, frames[f])
    assert abs(times[1] - times[0] - 0.4) > 0.01  # the first difference is off
    assert out.frame_step == pytest.approx((times[-1] - times[0]) / 11, abs=1e-12)
    assert abs(out.frame_step - 0.4) < 0.006


def test_samples_and_bare_model(predictor):
    sp = StreamingPredictor(predictor.model, samples=5, seed=3)
    assert sp.sampler == EvalConfig().sampler == "scene_halton"
    for f, det in scene(9).items():
        out = sp.update(f, det)
    assert out.samples.shape == (len(out.ids), 5, 12, 2) and np.isfinite(out.samples).all()
    sp = StreamingPredictor(predictor, samples=2)
    assert sp.sampler == predictor.cfg.eval.sampler


def test_validation(predictor):
    sp = StreamingPredictor(predictor)
    with pytest.raises(ValueError, match="duplicate"):
        sp.update(0, [(1, 0.0, 0.0), (1, 1.0, 1.0)])
    with pytest.raises(ValueError, match="NaN"):
        sp.update(0, [(1, np.nan, 0.0)])
    with pytest.raises(ValueError, match="NaN"):
        sp.update(0, [(1, np.inf, 0.0)])
    with pytest.raises(ValueError, match=r"\(n, 3\)"):
        sp.update(0, [(1, 0.0)])
    sp.update(0, [(1, 0.0, 0.0)])
    with pytest.raises(ValueError, match="increase"):
        sp.update(0, [(1, 0.0, 0.0)])
    with pytest.raises(ValueError):
        StreamingPredictor(predictor, samples=-1)
    with pytest.raises(ValueError, match=r"rows of id, x, y numbers, got dict"):
        sp.update(1, {1: (0.0, 0.0)})
    with pytest.raises(ValueError, match="this one has none"):  # a learned sampler needs a model with one
        StreamingPredictor(predictor, samples=20, sampler="purposive")


def test_learned_sampler_checkpoint_streams():
    """checkpoints/sdd_purposive.pt: its configured sampler is the learned one (K fixed at 20)."""
    from ssagcn.inference.predict import Predictor
    from ssagcn.data.datasets.sdd import SDD_PURPOSIVE_CHECKPOINT

    predictor = Predictor.from_checkpoint(SDD_PURPOSIVE_CHECKPOINT)
    with pytest.raises(ValueError, match="draws 20 samples, not 5"):
        StreamingPredictor(predictor, samples=5)
    sp = StreamingPredictor(predictor, samples=20)
    for f in range(9):
        out = sp.update(12 * f, [(1, 100.0 + 10 * f, 200.0), (2, 300.0, 100.0 + 8 * f)])
    assert sp.sampler == "purposive" and out.samples.shape == (2, 20, 12, 2) and np.isfinite(out.samples).all()


def test_stream_of_a_far_away_scene_is_the_translated_stream(predictor):
    """The history is kept in float64 and re-centred before the model: a scene 1e7 m away streams
    the same forecast, translated, to 1 mm."""
    frames = scene()
    near, far = StreamingPredictor(predictor, samples=4, seed=1), StreamingPredictor(predictor, samples=4, seed=1)
    shift = np.array([1e7, 3e6])
    for f in sorted(frames):
        det = frames[f]
        a = near.update(f, det)
        b = far.update(f, np.column_stack([det[:, 0], det[:, 1:] + shift]))
    assert len(a.ids) > 0
    np.testing.assert_allclose(b.mean - shift, a.mean, atol=1e-3, rtol=0)
    np.testing.assert_allclose(b.samples - shift, a.samples, atol=1e-3, rtol=0)


def test_a_bad_detection_leaves_the_state_unchanged(predictor):
    frames = scene()
    sp = StreamingPredictor(predictor, samples=0)
    for f in sorted(frames)[:9]:
        sp.update(f, frames[f])
    before = (sp._hist.copy(), sp._count.copy(), sp._frame)
    with pytest.raises(ValueError, match="track .* beyond the accepted range"):
        sp.update(1000, np.array([[1, 0.0, 0.0], [2, 3e19, 1.0]]))
    with pytest.raises(ValueError, match="frame must be a number"):
        sp.update("abc", frames[sorted(frames)[9]])
    # what np.asarray or float() would take but no tracker means (trial 8): a bool id, a number as text
    for frame, rows, message in ((1000, [[True, 0.0, 0.0]], "detection row 0: track id True is a bool"),
                                 (1000, np.array([[True, False, True]]), "got a bool array"),
                                 (1000, [[1, "1.5", 0.0]], r"detection row 0: x, y must be numbers, got \['1.5', 0.0\]"),
                                 (1000, [[1, None, 0.0]], r"detection row 0: x, y must be numbers, got \[None, 0.0\]"),
                                 (1000, np.array([("a", 1.0, 2.0)]), "pass a list of \\(id, x, y\\) tuples"),
                                 ("1000", frames[sorted(frames)[9]], "frame must be a number, got '1000'"),
                                 (True, frames[sorted(frames)[9]], "frame must be a number, got True")):
        with pytest.raises(ValueError, match=message):
            sp.update(frame, rows)
    np.testing.assert_array_equal(sp._hist, before[0])
    np.testing.assert_array_equal(sp._count, before[1])
    assert sp._frame == before[2]
    assert len(sp.update(sorted(frames)[9], frames[sorted(frames)[9]]).ids) > 0  # still streams


# ----------------------------------------------------------------------------- isolation, properties

from hypothesis import given, settings, strategies as st  # noqa: E402

from ssagcn.inference.streaming import _STATE  # noqa: E402


def _state(sp: StreamingPredictor) -> dict:
    return {k: getattr(sp, k).copy() if isinstance(getattr(sp, k), np.ndarray) else getattr(sp, k) for k in _STATE}


def _same_state(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) if isinstance(a[k], np.ndarray) else a[k] == b[k]
                                        for k in a)


#: ways to spoil one update: (what is done to the detections or the frame, what the error says)
SPOILERS = {
    "nan": (lambda f, d: (f, np.vstack([d, [[99, np.nan, 0.0]]])), r"track 99: NaN"),
    "inf": (lambda f, d: (f, np.vstack([d, [[98, 0.0, -np.inf]]])), r"track 98: NaN or infinite"),
    "duplicate": (lambda f, d: (f, np.vstack([d, d[:1]])), r"duplicate track id"),
    "huge": (lambda f, d: (f, np.vstack([d, [[97, 5e9, 0.0]]])), r"track 97: coordinate .* beyond"),
    "frame": (lambda f, d: (f - 1, d), r"frame must be finite and increase"),
}


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), spoil=st.lists(st.tuples(st.integers(1, 13), st.sampled_from(sorted(SPOILERS))),
                                                  max_size=4))
def test_rejected_updates_leave_the_state_and_later_forecasts_as_they_were(predictor, seed, spoil):
    """A random stream with spoiled updates in between: each is rejected with a ValueError naming
    the problem, the state is what it was, and every later forecast equals that of a stream that
    never saw the spoiled updates."""
    frames, bad = scene(seed=seed), dict(spoil)
    clean, hit = StreamingPredictor(predictor, samples=2, seed=3), StreamingPredictor(predictor, samples=2, seed=3)
    for f in sorted(frames):
        if f in bad:
            before = _state(hit)
            change, message = SPOILERS[bad[f]]
            with pytest.raises(ValueError, match=message):
                hit.update(*change(f, frames[f]))
            assert _same_state(_state(hit), before)
        a, b = clean.update(f, frames[f]), hit.update(f, frames[f])
        np.testing.assert_array_equal(a.ids, b.ids)
        np.testing.assert_array_equal(a.mean, b.mean)
        np.testing.assert_array_equal(a.samples, b.samples)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), dx=st.floats(-1e7, 1e7), dy=st.floats(-1e7, 1e7))
def test_a_translated_stream_gives_the_translated_forecast_and_keeps_ids(predictor, seed, dx, dy):
    frames, shift = scene(seed=seed), np.array([dx, dy])
    near, far = StreamingPredictor(predictor, samples=3, seed=1), StreamingPredictor(predictor, samples=3, seed=1)
    for f in sorted(frames):
        det = frames[f]
        a = near.update(f, det)
        b = far.update(f, np.column_stack([det[:, 0], det[:, 1:] + shift]))
        full = [i for i in det[:, 0] if all(i in frames[g][:, 0] for g in range(f - 7, f + 1) if g >= 0) and f >= 7]
        assert a.ids.tolist() == b.ids.tolist() == full  # the detected order, tracks with 8 positions only
        np.testing.assert_allclose(b.mean - shift, a.mean, atol=1e-3, rtol=0)
        np.testing.assert_allclose(b.samples - shift, a.samples, atol=1e-3, rtol=0)
        np.testing.assert_allclose(b.sigma, a.sigma, atol=1e-5, rtol=0)


def test_a_track_that_jumps_away_restarts_and_the_others_still_forecast(predictor, caplog):
    frames = scene()
    sp = StreamingPredictor(predictor)
    for f in range(9):
        sp.update(f, frames[f])
    det = frames[9].copy()
    det[det[:, 0] == 2, 1:] += 3e5  # id 2 jumps 300 km: another person under its id
    with caplog.at_level("WARNING", logger="ssagcn"):
        out = sp.update(9, det)
    assert list(out.dropped) == [2.0] and "two people under one id" in out.dropped[2.0] and "track 2: " in caplog.text
    assert sorted(out.ids) == [1.0, 3.0, 4.0, 6.0]  # every other track with 8 positions (5 came at frame 4)
    assert 2.0 in sp.active_ids  # it restarts from its latest position: no forecast until it has 8
    again = sp.update(10, frames[10])
    assert 2.0 not in again.ids and not again.dropped


def test_an_id_switch_or_reuse_restarts_the_tracks_it_joins(predictor, caplog):
    """Two walkers 4 m apart at 0.5 m/s swap ids (a tracker's id switch); an id left for two updates
    comes back on someone 24 m away, within max_missing. Each history would be two people's, whose
    forecast runs off at the jump's speed (before: tens of metres off, nothing said): both tracks of
    the switch, and the reused one, restart from their latest position with a reason, the others go
    on; 8 updates later they are forecast again. Walkers that turn hard (a 90 degree turn at 2 m/s) are
    kept. The batch path skips the same tracks with the same reason."""
    sp, swap_at = StreamingPredictor(predictor), 9
    for t in range(swap_at + 9):
        a, b, c = [0.2 * t, 0.0], [0.2 * t, 4.0], [0.8 * min(t, 8), 8.0 + 0.8 * max(t - 8, 0)]  # c turns 90 degrees
        if t >= swap_at:
            a, b = b, a
        out = sp.update(t, [(1, *a), (2, *b), (3, *c)])
        if t == swap_at:
            assert sorted(out.dropped) == [1, 2] and list(out.ids) == [3]
            assert all(type(k) is int for k in out.dropped)  # keyed as ids gives them (int64), not as float slots
            assert all("two people under one id" in why and "restarts from its latest position" in why
                       for why in out.dropped.values())
        elif t > swap_at:
            assert not out.dropped and sorted(out.ids) == ([1, 2, 3] if t >= swap_at + 7 else [3])
    reuse = StreamingPredictor(predictor, max_missing=3)
    for t in range(12):
        dets = [(1, 0.2 * t, 0.0)] + ([(4, 0.2 * t, 2.0)] if t < 9 else [(4, 0.2 * t + 24, 2.0)] if t >= 11 else [])
        out = reuse.update(t, dets)
    assert list(out.dropped) == [4.0] and list(out.ids) == [1]
    rows = np.array([(t, p, *xy) for t in range(12) for p, xy in
                     ((1, (0.2 * t, 4.0 if t >= 9 else 0.0)), (2, (0.2 * t, 0.0 if t >= 9 else 4.0)), (3, (0.2 * t, 9.0)))])
    fc = predictor.predict(rows, samples=0)
    assert list(fc.ped_ids) == [3] and sorted(fc.skipped) == [1, 2]
    assert all("two people under one id" in why for why in fc.skipped.values())



def test_one_glitching_track_never_takes_a_healthy_one_with_it(predictor):
    """Two tracks, one runs so fast that its history spans more than one scene can hold: only it is
    dropped; the other keeps its 8 positions and is forecast. A track that has moved far away
    as a whole (a compact history far from the others) is dropped as far, the others kept."""
    sp = StreamingPredictor(predictor)
    for k in range(8):  # b runs 1e4 units a step, steadily: no jump, but a span float32 cannot hold
        out = sp.update(k * 0.4, [("a", 0.5 * k, 0.0), ("b", 3.0, 1e4 * k)])
    assert list(out.ids) == ["a"] and list(out.dropped) == ["b"] and "it jumped" in out.dropped["b"]
    sp = StreamingPredictor(predictor)
    for k in range(8):
        out = sp.update(k, [(1, 0.5 * k, 0.0), (2, 3.0, 0.4 * k), (3, 2e5 + 0.3 * k, 0.0)])
    assert sorted(out.ids) == [1, 2] and list(out.dropped) == [3.0]
    assert "from the other tracks" in out.dropped[3.0]

def test_a_failed_forecast_leaves_the_state_as_it_was(predictor, monkeypatch):
    frames = scene()
    sp = StreamingPredictor(predictor, samples=5)
    for f in range(9):
        sp.update(f, frames[f])
    before = _state(sp)
    monkeypatch.setenv("SSAGCN_MAX_MEMORY", "1K")
    with pytest.raises(ValueError, match=r"needs about .* more than the limit of 1 KiB.*--max-memory"):
        sp.update(9, frames[9])
    assert _same_state(_state(sp), before)


@pytest.mark.parametrize("kwargs, message", [
    ({"samples": 2.5}, "samples must be a whole number"), ({"samples": True}, "samples must be a whole number"),
    ({"samples": -1}, "samples must be >= 0"), ({"max_missing": -2}, "max_missing must be >= 0"),
    ({"capacity": 0}, "capacity must be >= 1"), ({"seed": "x"}, "seed must be a whole number"),
    ({"sampler": "nope"}, "unknown sampler 'nope'"), ({"samples": 3, "sampler": "goal"}, "needs a model trained"),
    ({"sampler": "scene_halton"}, "sampler='scene_halton' applies to the samples, and samples=0 asks for none"),
    ({"seed": 3}, "seed=3 applies to the samples, and samples=0 asks for none"),
])
def test_constructor_arguments_are_checked_at_construction(predictor, kwargs, message):
    with pytest.raises(ValueError, match=message):
        StreamingPredictor(predictor, **kwargs)


def test_model_and_scene_must_be_what_they_say(predictor):
    with pytest.raises(TypeError, match="model must be"):
        StreamingPredictor("zara1")
    with pytest.raises(TypeError, match="scene must be"):
        StreamingPredictor(predictor, scene="walkable.png")


def test_integer_track_ids_come_back_as_integers(predictor):
    """Ids given as integers (Python ints in rows, or an integer array) come back as int64 in
    out.ids and active_ids, with the same forecasts as float ids; float ids stay float64."""
    frames = scene()
    as_float, as_rows, as_array = (StreamingPredictor(predictor) for _ in range(3))
    for f, det in frames.items():
        a = as_float.update(f, det)
        b = as_rows.update(f, [(int(i), x, y) for i, x, y in det])
        c = as_array.update(f, det.astype(np.int64))  # whole-number positions in the array: the same scene
        assert a.ids.dtype == np.float64 and b.ids.dtype == np.int64
        assert b.ids.tolist() == [int(i) for i in a.ids]
        np.testing.assert_allclose(b.mean, a.mean, atol=0)
        assert c.ids.dtype == np.int64
    assert as_rows.active_ids.dtype == np.int64 and as_float.active_ids.dtype == np.float64


def test_integer_ids_beyond_float64_are_refused_not_merged(predictor):
    """Two integer ids beyond 2^53 that float64 would make one track: refused (rows or an integer
    array), the state unchanged; 2^53 itself is exact and accepted."""
    sp = StreamingPredictor(predictor)
    for det in ([(2**53 + 1, 0.0, 0.0), (2**53, 5.0, 5.0)], np.array([[2**53 + 1, 0, 0], [2**53, 5, 5]])):
        with pytest.raises(ValueError, match=r"row 0: track id 9007199254740993 is beyond 2\^53"):
            sp.update(0, det)
    assert sp.active_ids.size == 0
    sp.update(0, [(2**53, 0.0, 0.0)])
    assert sp.active_ids.tolist() == [2**53]


def test_string_track_ids_give_the_numeric_stream_with_the_labels(predictor):
    """Detections with string ids (e.g. a tracker's "ped-3") forecast exactly what the same stream
    with numeric ids does, and every output names the tracks by their strings: ids, active_ids,
    error messages. One kind of id per stream; a rejected update does not keep its new labels."""
    frames = scene()
    label = {i: f"ped-{i}" for i in range(1, 7)}
    numeric, named = StreamingPredictor(predictor), StreamingPredictor(predictor)
    for f, det in frames.items():
        a = numeric.update(f, det)
        b = named.update(f, [(label[int(i)], x, y) for i, x, y in det])
        assert b.ids.tolist() == [label[int(i)] for i in a.ids]
        np.testing.assert_allclose(b.mean, a.mean, atol=0)
    assert sorted(named.active_ids.tolist()) == sorted(label[int(i)] for i in numeric.active_ids)
    with pytest.raises(ValueError, match="one kind in every update"):
        named.update(99, frames[0])
    with pytest.raises(ValueError, match="all numbers or all strings"):
        StreamingPredictor(predictor).update(0, [("a", 1.0, 2.0), (3, 1.0, 2.0)])
    with pytest.raises(ValueError, match=r"track 'ped-2': NaN"):
        named.update(100, [("ped-1", 1.0, 2.0), ("ped-2", float("nan"), 0.0), ("new", 0.0, 0.0)])
    with pytest.raises(ValueError, match=r"duplicate track id\(s\) in one update: \['ped-1'\]"):
        named.update(100, [("ped-1", 1.0, 2.0), ("ped-1", 1.5, 2.0)])
    assert "new" not in named._code  # the rejected update's label is forgotten with the rest


def test_no_shipped_eth_ucy_track_changes_its_step_beyond_the_jump_limit():
    """The jump limit (3.2 m between two 0.4 s steps) refuses no track of the shipped ETH/UCY
    recordings: their largest change is 1.16 m (experiments/results/graph/step_change_probe.txt)."""
    from ssagcn.inference.predict import jump_limit, step_changes
    from ssagcn.resources import DATASET_DIR

    largest = 0.0
    for path in sorted((DATASET_DIR / "eth_ucy" / "raw" / "all_data").glob("*.txt")):
        d = np.loadtxt(path)
        for p in np.unique(d[:, 1]):
            t = d[d[:, 1] == p]
            t = t[np.argsort(t[:, 0])]
            for run in np.split(t, np.flatnonzero(np.diff(t[:, 0]) != 10) + 1):
                largest = max(largest, float(step_changes(run[None, :, 2:4]).max(initial=0.0)))
    assert 1.1 < largest < jump_limit(0.4, 1.0) == pytest.approx(3.2)


def test_reset_returns_to_a_fresh_stream_and_empty_updates_keep_the_id_type(predictor):
    """``reset()`` forgets the tracks, the learned frame step and the draws: the same updates then
    give what a new stream gives, samples included. An empty update (``[]`` or a (0, 3) float array)
    says nothing of the ids' type: integer ids stay int64 after it (before: float64 after an empty
    float array), and an empty forecast has the dtypes of a full one (mean float64)."""
    frames = scene()
    sp = StreamingPredictor(predictor, samples=3, max_missing=1)
    first = [sp.update(f, frames[f]) for f in range(10)]
    assert len(first[-1].ids) and first[-1].samples.size
    sp.reset()
    assert len(sp.active_ids) == 0
    again = [sp.update(f * 7.0, frames[f]) for f in range(10)]  # another clock: the step is learned anew
    for a, b in zip(first, again):
        np.testing.assert_array_equal(a.ids, b.ids)
        np.testing.assert_array_equal(a.mean, b.mean)
        np.testing.assert_array_equal(a.samples, b.samples)
    ints = StreamingPredictor(predictor, max_missing=1)
    for k in range(8):
        ints.update(k, [(1, 0.4 * k, 0.0), (2, 0.0, 0.4 * k)])
    empty = ints.update(8, np.zeros((0, 3)))
    assert empty.mean.dtype == np.float64 and empty.mean.shape == (0, 12, 2) and empty.sigma.dtype == np.float32
    out = ints.update(9, [(1, 0.4 * 9, 0.0), (2, 0.0, 0.4 * 9)])
    assert ints.active_ids.dtype == np.int64 and out.ids.dtype == np.int64


def test_a_stream_forecast_names_the_frames_it_forecasts(predictor):
    """``StreamForecast.frames``: the frame of each future step, from the step the stream uses
    (learned from the first two updates, or given), as ``Forecast.frames`` has for a file."""
    first = StreamingPredictor(predictor).update(5.0, [(1, 0.0, 0.0)])
    with pytest.raises(ValueError, match="frame step is not known before its second update"):
        first.frames
    for given in (None, 0.4):
        sp = StreamingPredictor(predictor, frame_step=given)
        for k in range(8):
            out = sp.update(100.0 + 0.4 * k, [(1, 0.5 * k, 0.0), (2, 0.0, 0.5 * k)])
        np.testing.assert_allclose(out.frames, 100.0 + 0.4 * 7 + 0.4 * np.arange(1, 13))
        rows = [(100.0 + 0.4 * k, p, 0.5 * k * (p == 1), 0.5 * k * (p == 2)) for k in range(8) for p in (1, 2)]
        np.testing.assert_allclose(out.frames, predictor.predict(np.array(rows), samples=0).frames)


def test_an_empty_sampler_name_is_refused_as_predict_refuses_it(predictor):
    """sampler="" is no sampler name: refused, as Predictor.predict refuses it (re-check 8)."""
    with pytest.raises(TypeError, match="sampler must be a sampler name"):
        StreamingPredictor(predictor, samples=20, sampler="")


def test_the_first_forecast_notes_a_video_trackers_rate_or_gps_degrees_once(predictor, caplog):
    """A stream fed every frame of a 25 fps tracker reads each as a 0.4 s step (walkers at a tenth of
    their pace), and one fed GPS degrees reads them as metres: the first forecast logs a note, once;
    frame_step= (the step is then the caller's) or units="m" vouch, and a walking pace gets none."""
    rng = np.random.default_rng(2)
    vel = rng.uniform(1.0, 1.8, (4, 1)) * np.array([[0.6, 0.8]])

    def run(scale, offset=0.0, **kw):
        sp = StreamingPredictor(predictor, **kw)
        caplog.clear()
        with caplog.at_level("WARNING", logger="ssagcn"):
            for f in range(12):
                sp.update(f, np.column_stack([np.arange(1, 5), offset + vel * f * scale]))
        return [r.getMessage() for r in caplog.records]

    video = run(1 / 25)
    assert len(video) == 1 and "frames are 1 apart" in video[0] and "call update once per 0.4 s" in video[0]
    assert run(1 / 25, frame_step=1) == [] and run(0.4) == []
    gps = run(0.4 / 111_320, offset=np.array([8.54, 47.37]))
    assert len(gps) == 1 and "degrees of latitude and longitude" in gps[0]
    assert run(0.4 / 111_320, offset=np.array([8.54, 47.37]), units="m", frame_step=1) == []
