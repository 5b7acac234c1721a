"""The speed benchmarks still run (they are not timed here, docs/speed.md): the streaming and crowd
benchmarks at tiny sizes, and the goal sampler's streaming part for two updates. A benchmark that
breaks when the library changes (a refused argument, a renamed function) fails here, not in the
next person's measurement."""

import subprocess
import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


@pytest.mark.parametrize("argv", [["bench_streaming.py", "--updates", "3", "--pedestrians", "5"],
                                  ["bench_crowd.py", "--updates", "3", "--sizes", "10"]])
def test_benchmark_runs_at_a_tiny_size(argv):
    done = subprocess.run([sys.executable, *argv], cwd=BENCHMARKS, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "p99" in done.stdout or "ms" in done.stdout


def test_goal_benchmark_streaming_part(monkeypatch):
    monkeypatch.syspath_prepend(str(BENCHMARKS))
    import bench_goal

    rt = str(bench_goal.resolve("sdd_goal_rt"))  # the cheapest goal model: a 4-member sdd_goal update takes 1 s
    times = bench_goal.stream_times(rt, updates=2)
    assert set(times) == {"scene_halton", "goal"}
    assert all(t["updates"] == 2 and 0 < t["p50_ms"] <= t["p99_ms"] and t["cpu_p99_ms"] > 0 for t in times.values())
    assert times["goal"]["ratio_p50"] > 0 and "ratio_p50" not in times["scene_halton"]
    assert set(bench_goal.stream_times(rt, updates=2, reference=False)) == {"goal"}
