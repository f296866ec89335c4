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

# A test process that dies of a signal (a native crash) fails the run; -X faulthandler prints
# the Python trace of every thread first.
test: build
	$(PY) -X faulthandler -m pytest -q tests
	$(MAKE) test-compat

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
	$(PY) bench/live_myoarm.py
	$(PY) bench/c3d_read.py
	$(PY) bench/myoarm.py
	$(PY) bench/direct.py
	$(PY) bench/batch.py

clean:
	rm -rf out dist wheels

# The Blender layer under the other supported builds: 4.2 LTS (legacy Action.fcurves), 4.5 LTS
# (slotted Actions with the legacy proxy) and 5.2 LTS (Python 3.13, NumPy 2; tools/setup_venv.sh);
# 5.0 (slotted only) is the main venv. The install test runs on 5.0 (main run) and on 5.2 (the
# zip's cp313 wheels), each with the builder of the bpy it runs in. A crash fails the run (faulthandler
# trace kept), as in the main run.
COMPAT_VERSIONS := 4.2.23 4.5.4 5.2.3
test-compat: $(STAMP)
	@for v in $(COMPAT_VERSIONS); do \
	  PYTHON=$(PYTHON) BPY_VERSION=$$v bash tools/setup_venv.sh || exit 1; \
	  venv=.venv-bpy$$(echo $$v | cut -d. -f1-2 | tr -d .); \
	  echo "== Blender $$v ($$venv)"; \
	  $$venv/bin/python -X faulthandler -m pytest -q tests/blender --deselect tests/blender/test_install.py || exit 1; \
	done
	@echo "== Blender 5.2.3: the install test with the zip's cp313 wheels"
	.venv-bpy52/bin/python -X faulthandler -m pytest -q tests/blender/test_install.py
