"""Tests of ssagcn.data: file parsing, windowing, shipped splits, checksums, cache and batches."""

from __future__ import annotations

import re
import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest
import torch

import ssagcn.data.windows as data_mod
from ssagcn.config import DEFAULT_DATA_ROOT, DataConfig, GraphConfig, load_config
from ssagcn.io.checksums import ChecksumError
from ssagcn.io.tracks import DataFormatError, read_tracks
from ssagcn.data.windows import build_windows, cache_key, load_windows, split_files, windows_from_tracks
from ssagcn.data.datasets import load_split
from ssagcn.data.batches import collate

SEQ_LEN = 20
OBS_LEN = 8


# ----------------------------------------------------------------------------- helpers


def write_rows(path: Path, rows, sep: str = "\t") -> Path:
    path.write_text("".join(sep.join(f"{v:g}" for v in row) + "\n" for row in rows))
    return path


def track_table(presence: dict[int, list[int]], frame_step: int = 10, seed: int = 0) -> np.ndarray:
    """``presence[ped] = list of frame indices`` -> (M, 4) table of frame, ped, x, y (random walk)."""
    rng = np.random.default_rng(seed)
    rows = []
    for ped, idx in presence.items():
        start = rng.uniform(-5, 5, size=2)
        steps = rng.normal(0, 0.3, size=(max(idx) + 1, 2))
        xy = start + np.cumsum(steps, axis=0)
        for k in idx:
            rows.append([k * frame_step, ped, round(xy[k, 0], 3), round(xy[k, 1], 3)])
    rows.sort(key=lambda r: (r[0], r[1]))
    return np.asarray(rows, dtype=np.float64)


def synthetic_file(path: Path, seed: int = 0) -> Path:
    """30 frames, agent counts varying between windows (sizes 2..4)."""
    presence = {
        1: list(range(30)),
        2: list(range(0, 25)),
        3: list(range(5, 30)),
        4: [k for k in range(30) if k != 15],
        5: list(range(0, 22)),
    }
    return write_rows(path, track_table(presence, seed=seed))


def assert_names_file_and_line(err: pytest.ExceptionInfo, path: Path, *lines: int) -> None:
    msg = str(err.value)
    assert str(path) in msg, msg
    rest = msg.replace(str(path), "")
    for line in lines:
        assert re.search(rf"(?<![\d.]){line}(?![\d.])", rest), f"line {line} not named in {msg!r}"


# ----------------------------------------------------------------------------- read_tracks


def test_read_tracks_missing_column_names_file_and_line(tmp_path):
    f = tmp_path / "bad.txt"
    # line 1 ok, line 2 blank, line 3 comment, line 4 ok, line 5 has 3 columns
    f.write_text("0\t1\t1.0\t2.0\n\n# a comment\n10\t1\t1.5\t2.5\n10\t2\t7.0\n")
    with pytest.raises(DataFormatError) as err:
        read_tracks(f).data
    assert_names_file_and_line(err, f, 5)
    assert "column" in str(err.value)


def test_read_tracks_non_numeric_names_file_and_line(tmp_path):
    f = tmp_path / "bad.txt"
    f.write_text("0 1 1.0 2.0\n10 1 1.5 2.5\n10 2 abc 3.0\n")
    with pytest.raises(DataFormatError) as err:
        read_tracks(f).data
    assert_names_file_and_line(err, f, 3)


@pytest.mark.parametrize("bad", ["nan", "NaN", "inf", "-inf"])
def test_read_tracks_nan_inf_names_file_and_line(tmp_path, bad):
    f = tmp_path / "bad.txt"
    f.write_text(f"0 1 1.0 2.0\n10 1 1.5 2.5\n20 1 1.5 2.5\n20 2 {bad} 3.0\n")
    with pytest.raises(DataFormatError) as err:
        read_tracks(f).data
    assert_names_file_and_line(err, f, 4)


def test_read_tracks_duplicate_pedestrian_in_frame_names_both_lines(tmp_path):
    f = tmp_path / "dup.txt"
    f.write_text(
        "40 7 1.0 1.0\n"  # 1
        "40 8 1.0 1.0\n"  # 2
        "50 7 1.5 1.5\n"  # 3
        "50 8 1.5 1.5\n"  # 4
        "40 7 9.0 9.0\n"  # 5: duplicate of line 1
    )
    with pytest.raises(DataFormatError) as err:
        read_tracks(f).data
    assert_names_file_and_line(err, f, 1, 5)


def test_read_tracks_same_ped_in_different_frames_is_fine(tmp_path):
    f = tmp_path / "ok.txt"
    f.write_text("40 7 1.0 1.0\n50 7 1.5 1.5\n40 8 1.0 1.0\n")
    assert read_tracks(f).data.shape == (3, 4)


def test_read_tracks_tab_and_space_separated(tmp_path):
    rows = [[0, 1, 1.25, -2.5], [0, 2, 3.0, 4.0], [10, 1, 1.5, -2.25], [10, 2, 3.5, 4.5]]
    tab = write_rows(tmp_path / "tab.txt", rows, sep="\t")
    space = write_rows(tmp_path / "space.txt", rows, sep=" ")
    multi = write_rows(tmp_path / "multi.txt", rows, sep="   ")
    mixed = tmp_path / "mixed.txt"
    mixed.write_text("".join(f"{r[0]:g}\t{r[1]:g} {r[2]:g}  \t{r[3]:g}\n" for r in rows))
    expected = np.asarray(rows, dtype=np.float64)
    for f in (tab, space, multi, mixed):
        got = read_tracks(f).data
        assert got.dtype == np.float64
        np.testing.assert_array_equal(got, expected)


# ----------------------------------------------------------------------------- empty / short files


def _no_warning_windows(files, *args):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        return build_windows(files, *args)


def test_empty_file_gives_zero_windows(tmp_path):
    """Alone, an empty file gives an empty set and no warning (its caller refuses the empty set
    in one line); beside a file with windows, a warning names it."""
    f = tmp_path / "empty.txt"
    f.write_text("")
    ws = _no_warning_windows([f], SEQ_LEN, 2)
    assert len(ws) == 0
    assert ws.num_agents == 0
    assert ws.traj.shape == (0, SEQ_LEN, 2)
    good = write_rows(tmp_path / "good.txt", track_table({1: list(range(20)), 2: list(range(20))}))
    with pytest.warns(UserWarning, match="empty.txt") as caught:
        assert len(build_windows([f, good], SEQ_LEN, 2)) == 1
    assert len(caught) == 1


def test_too_short_files_give_zero_windows(tmp_path):
    f = write_rows(tmp_path / "short.txt", track_table({1: list(range(19)), 2: list(range(19))}))
    g = write_rows(tmp_path / "shorter.txt", track_table({1: list(range(5)), 2: list(range(5))}))
    ws = _no_warning_windows([f, g], SEQ_LEN, 2)
    assert len(ws) == 0
    assert ws.traj.shape == (0, SEQ_LEN, 2) and ws.files == [str(f), str(g)]


def test_exactly_seq_len_frames_gives_one_window_without_warning(tmp_path):
    f = write_rows(tmp_path / "ok.txt", track_table({1: list(range(20)), 2: list(range(20))}))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ws = build_windows([f], SEQ_LEN, 2)
    assert len(ws) == 1
    assert ws.sizes.tolist() == [2]


def test_short_file_next_to_good_file_keeps_good_windows(tmp_path):
    short = write_rows(tmp_path / "short.txt", track_table({1: list(range(5)), 2: list(range(5))}))
    good = write_rows(tmp_path / "good.txt", track_table({1: list(range(21)), 2: list(range(21))}))
    with pytest.warns(UserWarning, match="short.txt"):
        ws = build_windows([short, good], SEQ_LEN, 2)
    assert len(ws) == 2
    assert ws.file_index.tolist() == [1, 1]


# ----------------------------------------------------------------------------- windows_from_tracks


def test_missing_pedestrian_excluded_from_window():
    # frames 0,10,20,30,40; ped 1 everywhere, ped 2 missing from frame 30 (index 3)
    data = track_table({1: [0, 1, 2, 3, 4], 2: [0, 1, 2, 4]})
    traj, offsets, ped_ids, starts = windows_from_tracks(data, seq_len=3, min_peds=1)
    # windows: [0,10,20] -> peds 1,2; [10,20,30] -> ped 1; [20,30,40] -> ped 1
    assert starts.tolist() == [0, 10, 20]
    assert offsets.tolist() == [0, 2, 3, 4]
    assert ped_ids.tolist() == [1, 2, 1, 1]
    assert traj.shape == (4, 3, 2)
    # window 1 holds ped 1 at frames 10, 20, 30
    ped1 = data[data[:, 1] == 1]
    np.testing.assert_allclose(traj[2], ped1[1:4, 2:4].astype(np.float32))
    # window 0 row 1 is ped 2 at frames 0, 10, 20
    ped2 = data[data[:, 1] == 2]
    np.testing.assert_allclose(traj[1], ped2[0:3, 2:4].astype(np.float32))


def test_windows_below_min_peds_dropped():
    data = track_table({1: [0, 1, 2, 3, 4], 2: [0, 1, 2, 4], 3: [0, 1, 2, 3, 4]})
    # seq_len 3: window 0 has 3 peds, windows 1 and 2 have 2 (ped 2 missing at index 3)
    _, offsets, _, starts = windows_from_tracks(data, seq_len=3, min_peds=3)
    assert starts.tolist() == [0]
    assert offsets.tolist() == [0, 3]
    _, offsets, _, starts = windows_from_tracks(data, seq_len=3, min_peds=2)
    assert starts.tolist() == [0, 10, 20]
    assert offsets.tolist() == [0, 3, 5, 7]
    traj, offsets, ped_ids, starts = windows_from_tracks(data, seq_len=3, min_peds=4)
    assert len(starts) == 0 and offsets.tolist() == [0] and traj.shape == (0, 3, 2)


def test_stride_one_window_count():
    # 10 frames, 2 peds everywhere, windows of 4 frames: 10 - 4 + 1 = 7 windows, starts 0,10,..,60
    data = track_table({1: list(range(10)), 2: list(range(10))})
    traj, offsets, ped_ids, starts = windows_from_tracks(data, seq_len=4, min_peds=2)
    assert len(starts) == 7
    assert starts.tolist() == [0, 10, 20, 30, 40, 50, 60]
    assert offsets.tolist() == [0, 2, 4, 6, 8, 10, 12, 14]
    # consecutive windows overlap by 3 frames (stride 1)
    np.testing.assert_array_equal(traj[0, 1:], traj[2, :3])


def test_frame_gap_counts_as_one_step():
    # frame numbers 0, 10, 20, 500, 510 (a 480-frame gap): 5 unique frames -> 3 windows of 3
    rows = []
    for f, x in zip([0, 10, 20, 500, 510], range(5)):
        rows.append([f, 1, float(x), 0.0])
        rows.append([f, 2, float(x), 1.0])
    data = np.asarray(rows, dtype=np.float64)
    traj, offsets, _, starts = windows_from_tracks(data, seq_len=3, min_peds=2)
    assert starts.tolist() == [0, 10, 20]
    assert len(offsets) - 1 == 3
    # the window starting at 20 spans frames 20, 500, 510 as three consecutive steps
    np.testing.assert_array_equal(traj[4, :, 0], [2.0, 3.0, 4.0])


def test_unsorted_input_rows_give_same_windows():
    data = track_table({1: list(range(6)), 2: list(range(6)), 3: list(range(1, 6))})
    shuffled = data[np.random.default_rng(1).permutation(len(data))]
    a = windows_from_tracks(data, seq_len=4, min_peds=2)
    b = windows_from_tracks(shuffled, seq_len=4, min_peds=2)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)


# ----------------------------------------------------------------------------- shipped splits


@pytest.mark.parametrize(
    "split,expected", [("eth", 70), ("hotel", 301), ("univ", 947), ("zara1", 602), ("zara2", 921)]
)
def test_shipped_test_split_window_counts(split, expected):
    cfg = load_config(split=split)
    ws = load_split(cfg.data, "test", use_cache=False)
    assert len(ws) == expected
    assert ws.traj.shape[1:] == (cfg.data.obs_len + cfg.data.pred_len, 2)
    assert (ws.sizes >= cfg.data.min_peds).all()


# ----------------------------------------------------------------------------- checksums


def _copy_split_with_sums(tmp_path: Path, split: str = "eth") -> Path:
    root = tmp_path / "data"
    shutil.copytree(DEFAULT_DATA_ROOT / split, root / split)
    lines = []
    for f in sorted((root / split).rglob("*.txt")):
        rel = f.relative_to(root).as_posix()
        lines.append(f"{data_mod.sha256_file(f)}  ./{rel}\n")
    (root / "SHA256SUMS").write_text("".join(lines))
    return root


def test_shipped_sums_format_matches_copy(tmp_path):
    """The SHA256SUMS written by the helper matches the shipped one for the eth split."""
    root = _copy_split_with_sums(tmp_path)
    shipped = {
        line for line in (DEFAULT_DATA_ROOT / "SHA256SUMS").read_text().splitlines() if "./eth/" in line
    }
    ours = set((root / "SHA256SUMS").read_text().splitlines())
    assert ours == shipped


def test_checksum_mismatch_raises(tmp_path):
    root = _copy_split_with_sums(tmp_path)
    files = split_files(root, "eth", "test")  # intact copy verifies
    assert [f.name for f in files] == ["biwi_eth.txt"]
    target = root / "eth" / "test" / "biwi_eth.txt"
    raw = bytearray(target.read_bytes())
    i = raw.index(b"8.46")  # first row "780\t1.0\t8.46\t3.59": change one digit, still a valid file
    raw[i] = ord("9")
    target.write_bytes(bytes(raw))
    read_tracks(target).data  # still parses: only the checksum can catch this
    with pytest.raises(ChecksumError, match="biwi_eth.txt"):
        split_files(root, "eth", "test")
    # other phases are untouched and still verify; verify=False skips the check
    assert split_files(root, "eth", "train")
    assert split_files(root, "eth", "test", verify=False) == files


def test_shipped_data_verifies():
    for split in ("eth", "zara1"):
        for phase in ("train", "val", "test"):
            assert split_files(DEFAULT_DATA_ROOT, split, phase)


# ----------------------------------------------------------------------------- cache


def test_cache_roundtrip_and_key_changes(tmp_path, monkeypatch):
    src = tmp_path / "src"
    src.mkdir()
    cache = tmp_path / "cache"
    f = synthetic_file(src / "a.txt")
    dcfg, gcfg = DataConfig(), GraphConfig()

    ws1 = load_windows([f], dcfg, gcfg, cache_dir=cache)
    written = sorted(cache.glob("*.npz"))
    assert len(written) == 1
    assert written[0].name == f"windows-{cache_key([f], dcfg, gcfg)}.npz"
    assert len(ws1) > 0 and ws1.graphs is not None

    # second call must come from the cache: building is made impossible
    def boom(*args, **kwargs):
        raise AssertionError("cache miss: windows rebuilt")

    monkeypatch.setattr(data_mod, "build_windows", boom)
    ws2 = load_windows([f], dcfg, gcfg, cache_dir=cache)
    monkeypatch.undo()
    np.testing.assert_array_equal(ws2.traj, ws1.traj)
    np.testing.assert_array_equal(ws2.offsets, ws1.offsets)
    np.testing.assert_array_equal(ws2.graphs, ws1.graphs)
    np.testing.assert_array_equal(ws2.graph_offsets, ws1.graph_offsets)
    np.testing.assert_array_equal(ws2.ped_ids, ws1.ped_ids)
    np.testing.assert_array_equal(ws2.start_frames, ws1.start_frames)
    assert len(sorted(cache.glob("*.npz"))) == 1

    keys = {cache_key([f], dcfg, gcfg)}
    # a setting that shapes the graphs
    for g in (GraphConfig(theta=0.2), GraphConfig(kernel="stgcnn"), None):
        k = cache_key([f], dcfg, g)
        assert k not in keys
        keys.add(k)
    ws_theta = load_windows([f], dcfg, GraphConfig(theta=0.2), cache_dir=cache)
    assert len(sorted(cache.glob("*.npz"))) == 2
    assert not np.array_equal(ws_theta.graphs, ws1.graphs)
    # a setting that shapes the windows
    k = cache_key([f], DataConfig(min_peds=3), gcfg)
    assert k not in keys
    keys.add(k)
    load_windows([f], DataConfig(min_peds=3), gcfg, cache_dir=cache)
    assert len(sorted(cache.glob("*.npz"))) == 3
    # the file content
    synthetic_file(f, seed=1)
    k = cache_key([f], dcfg, gcfg)
    assert k not in keys
    ws3 = load_windows([f], dcfg, gcfg, cache_dir=cache)
    assert len(sorted(cache.glob("*.npz"))) == 4
    assert (cache / f"windows-{k}.npz").is_file()
    assert not np.array_equal(ws3.traj, ws1.traj)


def test_string_ids_name_the_agents_through_the_cache_and_saved_predictions(tmp_path, monkeypatch):
    """A file of string ids and a file of numeric ids: every window names its agents as its own file
    does (``agent_ids``), from a fresh build and from the cache alike, and a predictions file keeps
    those names as ``ped_labels``, which ``load_window`` reads back. An older predictions file
    without them gives the numeric ids."""
    from ssagcn.evaluation.evaluate import save_predictions
    from ssagcn.evaluation.plots import load_window

    names = {1.0: "anna", 2.0: "#bob", 3.0: "carl", 4.0: "007", 5.0: "eve"}
    rows = np.loadtxt(synthetic_file(tmp_path / "numbers.txt"))
    text = tmp_path / "names.csv"
    text.write_text("frame,ped,x,y\n" + "".join(f"{r[0]:g},{names[r[1]]},{r[2]:g},{r[3]:g}\n" for r in rows))
    files, dcfg, cache = [text, tmp_path / "numbers.txt"], DataConfig(), tmp_path / "cache"
    built = load_windows(files, dcfg, None, cache_dir=cache)
    half = len(built) // 2
    assert half > 0 and (built.file_index[:half] == 0).all() and (built.file_index[half:] == 1).all()
    for w in range(half):
        named, numbered = built.agent_ids(w), built.agent_ids(w + half)
        assert all(isinstance(p, str) for p in named) and all(isinstance(p, int) for p in numbered)
        # the same window of both files: each name's track is its number's track
        by_name = dict(zip(named, built.tracks(w)))
        for p, track in zip(numbered, built.tracks(w + half)):
            np.testing.assert_array_equal(by_name[names[float(p)]], track)
    # codes are the sorted string ids: '#bob' 0, '007' 1, 'anna' 2, 'carl' 3, 'eve' 4
    assert built.agent_ids(0) == sorted(built.agent_ids(0))

    monkeypatch.setattr(data_mod, "build_windows", lambda *a, **k: pytest.fail("cache miss"))
    cached = load_windows(files, dcfg, None, cache_dir=cache)
    assert [cached.agent_ids(w) for w in range(len(cached))] == [built.agent_ids(w) for w in range(len(built))]

    preds = {"mean": cached.traj[:, 8:], "samples": np.repeat(cached.traj[:, None, 8:], 2, axis=1)}
    npz = tmp_path / "pred.npz"
    save_predictions(npz, cached, 8, preds, {"units": "m"})
    for w in (0, half):
        assert load_window(npz, w)["labels"] == [str(p) for p in cached.agent_ids(w)]
    with np.load(npz) as z:
        old = {k: z[k] for k in z.files if k != "ped_labels"}
    np.savez(npz, **old)
    assert load_window(npz, 0)["labels"] == [str(int(p)) for p in load_window(npz, 0)["ped_ids"]]


def test_cache_key_ignores_unrelated_setting_and_path(tmp_path):
    f = synthetic_file(tmp_path / "a.txt")
    g = tmp_path / "b.txt"
    g.write_bytes(f.read_bytes())
    assert cache_key([f], DataConfig(), GraphConfig()) == cache_key([g], DataConfig(split="eth"), GraphConfig())
    assert cache_key([f], DataConfig(), GraphConfig()) != cache_key([f], DataConfig(obs_len=7, pred_len=13), GraphConfig())


def _corrupt_cache(tmp_path: Path, how: str):
    f = synthetic_file(tmp_path / "a.txt")
    cache = tmp_path / "cache"
    dcfg, gcfg = DataConfig(), GraphConfig()
    ref = load_windows([f], dcfg, gcfg, cache_dir=cache)
    (path,) = cache.glob("*.npz")
    raw = path.read_bytes()
    path.write_bytes({"garbage": b"not a cache file" * 8, "truncated": raw[: len(raw) // 2], "empty": b""}[how])
    return f, cache, dcfg, gcfg, ref, path


def test_unreadable_cache_file_is_rebuilt(tmp_path):
    f, cache, dcfg, gcfg, ref, path = _corrupt_cache(tmp_path, "garbage")
    with pytest.warns(UserWarning, match="unreadable"):
        ws = load_windows([f], dcfg, gcfg, cache_dir=cache)
    np.testing.assert_array_equal(ws.traj, ref.traj)
    np.testing.assert_array_equal(ws.graphs, ref.graphs)
    with np.load(path) as z:  # rewritten
        np.testing.assert_array_equal(z["traj"], ref.traj)


@pytest.mark.parametrize("how", ["truncated", "empty"])
def test_truncated_cache_file_is_rebuilt(tmp_path, how):
    f, cache, dcfg, gcfg, ref, path = _corrupt_cache(tmp_path, how)
    with pytest.warns(UserWarning, match="unreadable"):
        ws = load_windows([f], dcfg, gcfg, cache_dir=cache)
    np.testing.assert_array_equal(ws.traj, ref.traj)


def test_use_cache_false_writes_nothing(tmp_path):
    f = synthetic_file(tmp_path / "a.txt")
    cache = tmp_path / "cache"
    load_windows([f], DataConfig(), GraphConfig(), cache_dir=cache, use_cache=False)
    assert not cache.exists() or not list(cache.iterdir())


# ----------------------------------------------------------------------------- collate


def test_collate_padding_mask_and_order(tmp_path):
    f = synthetic_file(tmp_path / "a.txt")
    # softmax_row graphs are not symmetric, so a transposed copy would be caught
    ws = load_windows([f], DataConfig(min_peds=1), GraphConfig(normalization="softmax_row"), use_cache=False)
    sizes = ws.sizes
    assert len(set(sizes.tolist())) >= 2, "fixture should give windows of different sizes"
    small = int(np.argmin(sizes))
    big = int(np.argmax(sizes))
    indices = [small, big, small]
    batch = collate(ws, indices, OBS_LEN)
    n_max = int(sizes.max())
    B = len(indices)
    assert batch.traj.shape == (B, SEQ_LEN, n_max, 2)
    assert batch.mask.shape == (B, n_max) and batch.mask.dtype == torch.bool
    assert batch.adj.shape == (B, OBS_LEN, n_max, n_max)
    assert batch.index.tolist() == indices
    for b, w in enumerate(indices):
        n = int(sizes[w])
        assert batch.mask[b].tolist() == [True] * n + [False] * (n_max - n)
        np.testing.assert_array_equal(batch.traj[b, :, :n].numpy(), ws.tracks(w).transpose(1, 0, 2).astype(np.float32))
        assert (batch.traj[b, :, n:] == 0).all()
        np.testing.assert_array_equal(batch.adj[b, :, :n, :n].numpy(), ws.graph(w, OBS_LEN))
        assert (batch.adj[b, :, n:, :] == 0).all()
        assert (batch.adj[b, :, :, n:] == 0).all()


def test_collate_without_graphs(tmp_path):
    f = synthetic_file(tmp_path / "a.txt")
    ws = build_windows([f], SEQ_LEN, 2)
    batch = collate(ws, [0, len(ws) - 1], OBS_LEN)
    assert batch.adj is None
    for b, w in enumerate([0, len(ws) - 1]):
        n = ws.sizes[w]
        np.testing.assert_array_equal(batch.traj[b, :, :n].numpy(), ws.tracks(w).transpose(1, 0, 2).astype(np.float32))
