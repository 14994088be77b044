# Quick start: `make run` (set up, then the main job: the default training) and `make test` (set up, then all tests).
VENV ?= .venv
PY := $(VENV)/bin/python

.PHONY: setup lock run test bench paper figures videos docs
setup:
	bash scripts/setup.sh

# Refresh requirements/lock.txt (exact versions and hashes of every dependency, Linux x86_64,
# Python 3.11) from pyproject.toml's ranges, with uv; then `make setup` installs it. TORCH_LINKS is
# where the CPU build of torch lies (a folder, or https://download.pytorch.org/whl/cpu/torch/).
TORCH_LINKS ?= /opt/wheels
lock:
	$(PY) -m pip install -q "uv>=0.9"
	$(VENV)/bin/uv pip compile pyproject.toml requirements/torch-cpu.in --extra test --extra ray --extra gym --extra docs \
	    --generate-hashes --find-links $(TORCH_LINKS) --python-version 3.11 --python-platform x86_64-manylinux_2_28 \
	    --no-header -q -o requirements/lock.txt

# A second `make run` continues (or just reports) the run instead of refusing to overwrite it.
RUN_DIR := runs/ptl_noise-seed0
run: setup
	$(PY) -m ptl_mj.train --out $(RUN_DIR) $(if $(wildcard $(RUN_DIR)/config.toml),--resume,)

test: setup
	$(PY) -m pytest

# The documentation site (mkdocs.yml, docs/): built into site/; --strict turns warnings
# (a broken link or anchor, a docstring mkdocstrings cannot read) into errors.
docs: setup
	$(PY) scripts/env_table.py
	NO_MKDOCS_2_WARNING=1 $(VENV)/bin/mkdocs build --strict --site-dir site

# Every benchmark, each recorded (command, date, load, build, CPU, result) in results/bench/NAME.json
bench: setup
	$(PY) -m ptl_mj.bench --record results/bench/step.json step
	$(PY) -m ptl_mj.bench --record results/bench/step_arm26.json step --model arm26
	$(PY) -m ptl_mj.bench --record results/bench/env.json env
	$(PY) -m ptl_mj.bench --record results/bench/train.json train
	$(PY) -m ptl_mj.bench --record results/bench/train_runs8.json train --runs 8
	$(PY) -m ptl_mj.bench --record results/bench/render.json render
	$(PY) -m ptl_mj.bench --record results/bench/sweep.json sweep
	$(PY) -m ptl_mj.bench --record results/bench/gym.json gym
	$(PY) -m ptl_mj.bench --record results/bench/vec.json vec
	$(PY) -m ptl_mj.bench --record results/bench/ppo.json ppo --impl sb3
	$(PY) -m ptl_mj.bench --record results/bench/sac.json sac --impl sb3

# The paper's experiment and its figures (results/paper/, README "Results")
paper: setup
	$(PY) -m ptl_mj.train --config paper --out results/paper

# Figures 8-11 read the runs' trajectory.npz, which is not committed: run `make paper` (and
# `python -m ptl_mj.train --config arm26_paper --out results/arm26`) first
# (Figs. 6-7 need only the committed metrics: python -m ptl_mj.figures RUNS --out DIR --only 6,7)
figures: setup
	$(PY) -m ptl_mj.figures results/paper --out results/paper/figures
	$(PY) -m ptl_mj.figures results/arm26 --out results/arm26/figures

videos: setup
	$(PY) -m ptl_mj.render results/paper/ptl_noise-seed0 --label "PTL with noises" --preset readme \
	    --out docs/ptl_reach_stable.mp4 --poster docs/ptl_reach_stable.png --poster-at 5
	$(PY) -m ptl_mj.render --compare results/paper/qnet-seed0 results/paper/qnet_noise-seed0 \
	    results/paper/ptl-seed0 results/paper/ptl_noise-seed0 --label "Q-network" --label "Q-network + noise" \
	    --label "PTL" --label "PTL + noise" --out docs/compare.mp4 --poster docs/compare.png --poster-at 6
