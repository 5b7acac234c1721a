"""The command line's conventions: lists as repeated or comma-separated flags, one spelling per
idea, --version, logging to stderr with -q / -v, --threads, and exit 2 with one line for user errors."""

import contextlib
import json
import subprocess
import sys

import pytest
import torch

from ssagcn import __version__
from ssagcn.cli import build_parser, main


def test_lists_repeat_or_take_commas():
    ap = build_parser()
    a = ap.parse_args(["evaluate", "--split", "eth,hotel", "--split", "zara1", "--seed", "0,1", "--seed", "4"])
    assert a.split == ["eth", "hotel", "zara1"] and a.seed == [0, 1, 4]
    b = ap.parse_args(["reproduce", "--only", "table1,table4", "--split", "univ"])
    assert b.only == ["table1", "table4"] and b.split == ["univ"]
    with pytest.raises(SystemExit):
        ap.parse_args(["evaluate", "--split", "eth,zara3"])
    with pytest.raises(SystemExit):  # no abbreviations: --out is not --out-dir
        ap.parse_args(["train", "--out", "x"])
    with pytest.raises(SystemExit):
        ap.parse_args(["evaluate", "--sampler", "bogus"])


def test_one_spelling_for_output_files_and_folders():
    ap = build_parser()
    for cmd in (["train"], ["train-sampler", "--pretrained", "zara1"]):
        a = ap.parse_args([*cmd, "--out-dir", "d", "--output", "f.pt"])
        assert (a.out_dir, a.output) == ("d", "f.pt")
    assert ap.parse_args(["reproduce", "--out-dir", "r"]).out_dir == "r"
    for cmd in (["merge-goal", "--checkpoint", "a.pt,b.pt"], ["set-sampler", "--pretrained", "sdd_goal"],
                ["export", "--pretrained", "zara1", "--format", "onnx"]):
        assert ap.parse_args([*cmd, "--output", "o"]).output == "o"


def test_version(capsys):
    """--version through the parser, and through the entry point without loading torch (the same line)."""
    with pytest.raises(SystemExit) as exit_info:
        main(["--version"])
    assert exit_info.value.code == 0 and capsys.readouterr().out.strip() == f"ssagcn {__version__}"
    code = ("import sys; sys.argv = ['ssagcn', '--version']; from ssagcn._entry import run; rc = run(); "
            "assert 'torch' not in sys.modules, 'torch was loaded'; sys.exit(rc)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0 and done.stdout == f"ssagcn {__version__}\n", done.stderr


def test_status_goes_to_stderr_and_quiet_hides_it(tmp_path, capsys):
    out = tmp_path / "r.json"
    assert main(["evaluate", "--split", "zara1", "--pretrained", "zara1", "--seed", "0", "--output", str(out)]) == 0
    captured = capsys.readouterr()
    assert "| ssagcn | K=1 |" in captured.out and f"written to {out}" in captured.err
    results = json.loads(out.read_text())
    assert results["command"] == f"ssagcn evaluate --split zara1 --pretrained zara1 --seed 0 --output {out}"
    assert results["ssagcn_version"] == __version__ and results["models"]["ssagcn"]["zara1"]["units"] == "m"
    assert main(["-q", "evaluate", "--split", "zara1", "--pretrained", "zara1", "--seed", "0", "--output", str(out)]) == 0
    assert capsys.readouterr().err == ""


def test_threads_are_left_alone_unless_asked(monkeypatch):
    before = torch.get_num_threads()
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    assert main(["params", "--split", "eth"]) == 0
    assert torch.get_num_threads() == before
    try:
        assert main(["--threads", "1", "params", "--split", "eth"]) == 0
        assert torch.get_num_threads() == 1
    finally:
        torch.set_num_threads(before)
    assert main(["--threads", "0", "params"]) == 2


def test_flag_that_does_not_apply_is_an_error(capsys):
    assert main(["evaluate", "--dataset", "sdd", "--split", "eth"]) == 2
    assert "--split does not apply to --dataset sdd" in capsys.readouterr().err
    assert main(["reproduce", "--force"]) == 2
    assert "need --retrain" in capsys.readouterr().err
    assert main(["evaluate", "--pretrained", "eth,hotel"]) == 2  # one label for two models
    assert "--name" in capsys.readouterr().err


def test_training_without_the_train_extra(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "lightning", None)  # as if not installed: import raises
    assert main(["train", "--split", "zara1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["ssagcn: error: training needs the 'train' extra (Lightning): pip install 'ssagcn[train]'"]


def test_user_config_inherits_the_shipped_base(tmp_path):
    from ssagcn.config import load_config

    cfg_file = tmp_path / "site.yaml"
    cfg_file.write_text("inherit: base.yaml\ndata:\n  split: site\ntrain:\n  epochs: 3\n")
    cfg = load_config(cfg_file)
    assert cfg.data.split == "site" and cfg.train.epochs == 3 and cfg.graph.normalization == "public"
    args = build_parser().parse_args(["train", "--config", str(cfg_file)])
    from ssagcn.cli import _config_from_args

    assert _config_from_args(args).data.split == "site"  # the file's own split, no default overrides it


@pytest.mark.parametrize("missing", ["matplotlib", "scipy.stats"])
def test_a_missing_optional_extra_is_one_line(monkeypatch, tmp_path, capsys, missing):
    monkeypatch.delitem(sys.modules, "ssagcn.evaluation.plots", raising=False)
    monkeypatch.setitem(sys.modules, missing, None)  # as if the plot extra were not installed
    assert main(["plot", "curves", "--run", str(tmp_path), "--output", str(tmp_path / "c.png")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"ssagcn: error: this needs {missing}, which comes with the 'plot' extra: pip install 'ssagcn[plot]'"]


def test_output_location_is_checked_before_the_work(tmp_path, capsys):
    (tmp_path / "afile").write_text("x")
    for bad, why in ((tmp_path, "is a folder"), (tmp_path / "afile" / "out.csv", "is a file, not a folder")):
        assert main(["predict", "--pretrained", "zara1", "--input", "nowhere.csv", "--output", str(bad)]) == 2
        assert why in capsys.readouterr().err  # reported before the (missing) input is even read
    assert main(["evaluate", "--split", "zara1", "--save-predictions", str(tmp_path)]) == 2
    assert "--save-predictions" in capsys.readouterr().err


def test_config_boundary_errors_are_one_line(tmp_path, capsys):
    """Malformed settings end with exit 2 and a line naming the key, never a traceback."""
    loop_a, loop_b = tmp_path / "a.yaml", tmp_path / "b.yaml"
    loop_a.write_text("inherit: b.yaml\n")
    loop_b.write_text("inherit: a.yaml\n")
    cases = [
        (["params", "--config", str(loop_a)], "loops back to itself"),
        (["params", "--set", "train.lr=!!python/object:os.system x"], "not plain YAML"),
        (["params", "--set", "train.lr=.inf"], "train.lr must be a finite number > 0"),
        (["params", "--set", "train.lr=0"], "train.lr must be a finite number > 0"),
        (["params", "--set", "model.hidden=0"], "model.hidden must be >= 1"),
        (["params", "--set", "train.monitor=val/bogus"], "train.monitor must be one of"),
        (["params", "--set", "train.lr=fast"], "train.lr must be a number, got 'fast'"),
    ]
    for argv, message in cases:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and message in err[0], (argv, err)


def test_numbers_yaml_leaves_as_strings_are_read():
    from ssagcn.config import load_config

    cfg = load_config(None, ["train.lr=1e-3", "train.weight_decay=5E-4", "train.epochs=1e2"])
    assert cfg.train.lr == 1e-3 and cfg.train.weight_decay == 5e-4 and cfg.train.epochs == 100


def test_evaluate_output_is_a_json_file(tmp_path, capsys):
    assert main(["evaluate", "--split", "zara1", "--seed", "0", "--output", str(tmp_path / "x.md")]) == 2
    assert "ends in .json" in capsys.readouterr().err and not (tmp_path / "x.md").exists()


def test_a_split_pattern_is_checked_on_the_splits_the_command_runs_over(monkeypatch):
    """With goal models shipped for zara1 and zara2 only, --pretrained '{split}_goal' is accepted
    with --split zara1,zara2 and refused (naming eth_goal) over all five splits."""
    import argparse

    import ssagcn.cli as cli
    from ssagcn.cli import _model_refs
    from ssagcn.config import ConfigError
    from ssagcn.zoo import list_models

    shipped = [m for m in list_models() if m not in ("eth_goal", "hotel_goal", "univ_goal")]
    monkeypatch.setattr(cli, "list_models", lambda: shipped)

    ns = argparse.Namespace(pretrained=["{split}_goal"], checkpoint=None, split=["zara1", "zara2"])
    assert _model_refs(ns) == ["{split}_goal"]
    with pytest.raises(ConfigError, match="--pretrained eth_goal: not a shipped model"):
        _model_refs(argparse.Namespace(pretrained=["{split}_goal"], checkpoint=None, split=None))


def test_a_closed_pipe_ends_quietly_with_exit_0(monkeypatch, capsys):
    """``ssagcn models | head -2``: when the reader stops, printing raises BrokenPipeError; that is
    exit 0 and no error line (a broken pipe is an OSError, which is otherwise an environment error,
    exit 2)."""
    import ssagcn.cli as cli

    def closed(args):
        raise BrokenPipeError(32, "Broken pipe")

    monkeypatch.setattr(cli, "cmd_models", closed)
    monkeypatch.setattr(sys, "stdout", sys.stdout)  # main points stdout at devnull; restored after the test
    assert main(["models"]) == 0
    assert "error" not in capsys.readouterr().err


def test_ctrl_c_while_the_package_loads_is_one_line_and_exit_130(monkeypatch, capsys):
    """The ``ssagcn`` command (``ssagcn._entry.run``) catches Ctrl-C during its imports (torch takes
    seconds to load), before ``main`` can: one line, exit 130 (before: a traceback from ``import
    torch`` and death by the signal)."""
    import builtins

    from ssagcn._entry import run

    real_import = builtins.__import__

    def interrupted(name, *args, **kwargs):
        if name == "ssagcn.cli":
            raise KeyboardInterrupt
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", interrupted)
    assert run() == 130
    err = capsys.readouterr().err
    assert err == "ssagcn: interrupted while loading; nothing was done\n"
    monkeypatch.setattr(builtins, "__import__", real_import)
    from ssagcn.cli import INTERRUPTED

    assert INTERRUPTED == 130


def test_debug_adds_the_traceback_and_keeps_exit_code_2(tmp_path, capsys, monkeypatch):
    """--debug (or SSAGCN_DEBUG) shows how a user error arose, then the same one line and exit 2
    (before: the exception escaped, exit 1)."""
    argv = ["predict", "--checkpoint", str(tmp_path / "nope.pt"), "--input", "x.csv", "--output", str(tmp_path / "o.csv")]
    assert main(argv) == 2
    plain = capsys.readouterr().err
    assert plain.strip() == f"ssagcn: error: checkpoint not found: {tmp_path / 'nope.pt'}"
    assert main(["--debug", *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith("Traceback") and "CheckpointError" in err and err.strip().splitlines()[-1] == plain.strip()
    monkeypatch.setenv("SSAGCN_DEBUG", "1")
    assert main(argv) == 2 and capsys.readouterr().err.startswith("Traceback")


@pytest.mark.parametrize("argv", [["evaluate", "--bogus"], ["--debug", "evaluate", "--sampler", "nope"], [],
                                  ["plot"], ["train", "--out", "x"]])
def test_usage_errors_are_one_line_and_exit_2(argv, capsys):
    """A usage error (unknown flag or value, missing command) is one line naming it, exit 2, no
    usage block and no traceback, with --debug too."""
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    err = capsys.readouterr().err
    assert exit_info.value.code == 2 and err.count("\n") == 1 and err.startswith("ssagcn")
    assert "error:" in err and "--help" in err and "usage:" not in err and "Traceback" not in err
    if argv == ["evaluate", "--bogus"]:  # named by the command whose --help lists its flags
        assert err.startswith("ssagcn evaluate: error: unrecognized arguments: --bogus (see ssagcn evaluate --help)")


def test_small_mistakes_get_messages_that_say_what_to_do(tmp_path, capsys):
    """A folder as --checkpoint, a missing predictions file, a JSON file as tracks, several models
    without --name, a global flag after the command, a key twice in dataset.yaml, a dataset.yaml
    that is a list: one line each, exit 2, saying what is wrong."""
    tracks = tmp_path / "t.csv"
    tracks.write_text("frame,ped,x,y\n" + "".join(f"{f},{p},{0.4 * f},{p}\n" for f in range(8) for p in (1, 2)))
    (tmp_path / "f.json").write_text("{}")
    data = tmp_path / "d"
    data.mkdir()
    cases = [
        (["predict", "--checkpoint", str(tmp_path), "--input", str(tracks), "--output", str(tmp_path / "o.csv")],
         "is a folder, not a file"),
        (["plot", "predictions", "--predictions", str(tmp_path / "nope.npz"), "--window", "0", "--output",
          str(tmp_path / "p.png")], "predictions file not found"),
        (["predict", "--pretrained", "zara1", "--input", str(tmp_path / "f.json"), "--output", str(tmp_path / "o.csv")],
         "tracks are a table of frame ped x y (.txt / .csv / .tsv), not a .json file"),
        (["evaluate", "--split", "zara1", "--pretrained", "zara1,zara1_goal"], "no --name for 2 models"),
        (["predict", "--pretrained", "zara1", "--input", str(tracks), "--output", str(tmp_path / "o.csv"),
          "--max-memory", "16G"], "--max-memory is a flag of ssagcn itself: put it before the command"),
    ]
    for argv, message in cases:
        with pytest.raises(SystemExit) if "--max-memory" in argv else contextlib.nullcontext():
            assert main(argv) == 2
        err = capsys.readouterr().err
        assert message in err and "Traceback" not in err, (argv, err)
    for text, message in (("units: m\nfps: 10\nfps: 25\n", "key 'fps' is given twice (line 3, column 1)"),
                          ("[]\n", "must be a mapping")):
        (data / "dataset.yaml").write_text(text)
        assert main(["evaluate", "--dataset", str(data), "--pretrained", "zara1"]) == 2
        err = capsys.readouterr().err.strip()
        assert message in err and len(err.splitlines()) == 1, err
