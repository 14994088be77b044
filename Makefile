# Quick start: `make run` (set up, then the main job) and `make test` (set up, then all tests).
VENV ?= .venv
PY := $(VENV)/bin/python

.PHONY: setup run test bench
setup:
	bash scripts/setup.sh

run: setup
	$(PY) -m ptl_mj.demo

test: setup
	$(PY) -m pytest

bench: setup
	$(PY) -m ptl_mj.bench step
