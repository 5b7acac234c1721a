# `make run` evaluates the default models on the five ETH/UCY splits (the val-chosen best, `{split}_goal`,
# and the paper-faithful SSAGCN) and prints the table (the full results go to runs/make_run/, outside
# version control; results/eth_ucy_test.json is the committed run);
# `make test` runs the test suite, a worker per core. Both create .venv and install the package when needed.
VENV ?= .venv
PY := $(VENV)/bin/python
export OMP_NUM_THREADS ?= 1
export PYTHONWARNINGS ?= ignore

.PHONY: install run test bench clean

$(VENV)/.installed: pyproject.toml constraints.txt
	python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -c constraints.txt -e ".[dev]"
	touch $@

install: $(VENV)/.installed

run: install
	$(VENV)/bin/ssagcn evaluate --output runs/make_run/eth_ucy_test.json

# one worker per core (pytest-xdist), each test file on one worker: its module fixtures are built
# once and its tests run in order, as in a plain `pytest` (which runs them all in one process)
test: install
	$(PY) -m pytest -n auto --dist loadfile

bench: install
	$(PY) benchmarks/bench_core.py --json results/bench_core.json
	$(PY) benchmarks/bench_scene.py --json results/bench_scene.json
	$(PY) benchmarks/bench_streaming.py --json results/bench_streaming.json
	$(PY) benchmarks/bench_export.py --json results/bench_export.json
	$(PY) benchmarks/bench_goal.py --json results/bench_goal.json
	$(PY) benchmarks/bench_crowd.py --json results/bench_crowd.json
	$(PY) benchmarks/plot_crowd.py --json results/bench_crowd.json --output docs/crowd_scaling.png

clean:
	rm -rf $(VENV) runs .pytest_cache
