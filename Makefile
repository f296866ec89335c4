# Synergist: two commands on a fresh machine: `make demo` and `make test`.
PYTHON ?= python3.11
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.synergist-stamp

.PHONY: demo test test-core test-blender build bench clean venv

venv: $(STAMP)

$(STAMP): requirements.txt tools/setup_venv.sh
	PYTHON=$(PYTHON) bash tools/setup_venv.sh
	touch $(STAMP)

demo: $(STAMP)
	$(PY) -m synergist demo --out out/demo

test: $(STAMP)
	$(PY) -m pytest -q tests

test-core: $(STAMP)
	$(PY) -m pytest -q tests/core

test-blender: $(STAMP)
	$(PY) -m pytest -q tests/blender

build: $(STAMP)
	$(PY) tools/build_extension.py

bench: $(STAMP)
	$(PY) bench/nmf.py
	$(PY) bench/sim.py
	$(PY) bench/optimise.py

clean:
	rm -rf out dist wheels
