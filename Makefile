# Two-command quick start: `make demo` and `make test` (each creates .venv on first use).
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp

.PHONY: demo test bench docs-figures analyses clean

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	# The CPU torch wheel first: an unpinned torch would pull a multi-GB CUDA build.
	$(PY) -m pip install -q torch==2.13.0
	$(PY) -m pip install -q -e ".[dev]"
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/ferl demo --out runs/demo

test: $(STAMP)
	OMP_NUM_THREADS=1 $(PY) -m pytest tests -n 2 --dist loadfile --no-loadscope-reorder

bench: $(STAMP)
	$(PY) bench/env_throughput.py
	$(PY) bench/train_throughput.py --iterations 4 --variant runtime.precision=bf16,runtime.n_envs=32
	$(PY) bench/worker_overhead.py

# Regenerates the committed pictures in docs/ (needs Debian's graphviz for the diagram).
docs-figures: $(STAMP)
	$(PY) analysis/render_model.py --out docs/figures/ranger_max.png
	$(PY) analysis/diagram_figure.py --out docs/figures/diagram.png
	$(PY) analysis/pd_gain_study.py --out docs/pd_gain_study.md

# Every per-policy analysis, in dependency order (gait_dynamics reads the evaluation): each
# script computes only what its cache lacks — after a ship or a replacement, the new names.
ANALYSES := evaluation_table fall_blocks robust seed_spread falls plant_step friction speed_cap action_noise humanlike stride_stability \
	gait_dynamics contact_threshold hop_or_skip results quadruped quadruped_dynamics quadruped_filmstrip \
	training_runs doc_blocks
analyses: $(STAMP)
	for a in $(ANALYSES); do OMP_NUM_THREADS=1 $(PY) analysis/$$a.py || exit 1; done

clean:
	rm -rf runs .pytest_cache
