# egomine: `make demo` sets up .venv and mines the synthetic demo; `make test` runs the tests.
VENV ?= .venv
PY := $(VENV)/bin/python
EGOMINE := $(VENV)/bin/egomine
manifest ?= manifests/synthetic.yaml
stage ?=

.DEFAULT_GOAL := default
.PHONY: default setup demo test bench qa report lint

default:
ifneq ($(stage),)
	$(EGOMINE) run $(stage) -m $(manifest)
else
	@echo "usage: make setup | demo | test | bench | qa | report | lint | stage=<name> [manifest=<file>]"
endif

setup: $(VENV)/.installed

# torch first, pinned: the CPU wheel on this machine; an unpinned torch pulls a multi-GB CUDA build.
$(VENV)/.installed: pyproject.toml
	python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q torch==2.13.0
	$(PY) -m pip install -q -e '.[dev,models,sim,ray]'
	touch $@

demo: setup
	$(EGOMINE) synth -m $(manifest)
	$(EGOMINE) run shard -m $(manifest)
	$(EGOMINE) run grasp_eval -m $(manifest)
	$(EGOMINE) report -m $(manifest) -o .egomine/report.html
	$(EGOMINE) status -m $(manifest)

test: setup
	$(PY) -m pytest

bench: setup
	$(EGOMINE) bench

qa: setup
	$(EGOMINE) qa -m $(manifest) -o .egomine/qa.rrd --stride 5

report: setup
	$(EGOMINE) report -m $(manifest) -o .egomine/report.html

lint: setup
	$(VENV)/bin/ruff check egomine stages tests
