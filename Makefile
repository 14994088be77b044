# Quick start: `make run` (set up, then the main job: the default training) and `make test` (set up, then all tests).
VENV ?= .venv
PY := $(VENV)/bin/python

.PHONY: setup run test bench paper figures videos
setup:
	bash scripts/setup.sh

# A second `make run` continues (or just reports) the run instead of refusing to overwrite it.
RUN_DIR := runs/ptl_noise-seed0
run: setup
	$(PY) -m ptl_mj.train --out $(RUN_DIR) $(if $(wildcard $(RUN_DIR)/config.toml),--resume,)

test: setup
	$(PY) -m pytest

bench: setup
	$(PY) -m ptl_mj.bench step
	$(PY) -m ptl_mj.bench env
	$(PY) -m ptl_mj.bench train
	$(PY) -m ptl_mj.bench train --runs 8
	$(PY) -m ptl_mj.bench render
	$(PY) -m ptl_mj.bench sweep
	$(PY) -m ptl_mj.bench gym

# The paper's experiment and its figures (results/paper/, README "Results")
paper: setup
	$(PY) -m ptl_mj.train --config paper --out results/paper

figures: setup
	$(PY) -m ptl_mj.figures results/paper --out results/paper/figures

videos: setup
	$(PY) -m ptl_mj.render results/paper/ptl_noise-seed0 --label "PTL with noises" --preset readme \
	    --out docs/ptl_reach_stable.mp4 --poster docs/ptl_reach_stable.png --poster-at 5
	$(PY) -m ptl_mj.render --compare results/paper/qnet-seed0 results/paper/qnet_noise-seed0 \
	    results/paper/ptl-seed0 results/paper/ptl_noise-seed0 --label "Q-network" --label "Q-network + noise" \
	    --label "PTL" --label "PTL + noise" --out docs/compare.mp4 --poster docs/compare.png --poster-at 6
