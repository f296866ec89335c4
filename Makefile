# Synergist: two commands on a fresh machine: `make demo` and `make test`.
PYTHON ?= python3.11
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.synergist-stamp

.PHONY: demo test test-core test-blender test-compat build bench clean venv

venv: $(STAMP)

$(STAMP): requirements.txt tools/setup_venv.sh
	PYTHON=$(PYTHON) bash tools/setup_venv.sh
	touch $(STAMP)

demo: $(STAMP)
	$(PY) -m synergist demo --out out/demo

test: build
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
	$(PY) bench/study.py
	$(PY) bench/live.py

clean:
	rm -rf out dist wheels

# The F-curve bridge under older Blender builds: 4.2 (legacy Action.fcurves) and 4.5 (slotted
# Actions with the legacy proxy); 5.0 (slotted only) is the main venv.
COMPAT := .venv-bpy42/.stamp .venv-bpy45/.stamp
.venv-bpy42/.stamp:
	$(PYTHON) -m venv .venv-bpy42 && .venv-bpy42/bin/pip install -q bpy==4.2.23 numpy==1.26.4 pytest==9.2.0 && touch $@
.venv-bpy45/.stamp:
	$(PYTHON) -m venv .venv-bpy45 && .venv-bpy45/bin/pip install -q bpy==4.5.4 numpy==1.26.4 pytest==9.2.0 && touch $@
test-compat: $(COMPAT)
	.venv-bpy42/bin/python -m pytest -q -p no:cacheprovider --noconftest tests/blender/test_fcurves.py
	.venv-bpy45/bin/python -m pytest -q -p no:cacheprovider --noconftest tests/blender/test_fcurves.py
