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

# A run whose process dies of a signal is run once more and says so (see test-compat below: the
# same rare segfault inside tests/blender/test_bridge_roundtrip.py, at an F-curve modifier write,
# seen twice on 5.0.1 in about 15 full runs, never in 23 runs of that file and its predecessors
# alone); a failing test fails at once.
test: build
	@$(PY) -X faulthandler -m pytest -q tests; rc=$$?; \
	if [ $$rc -gt 128 ]; then \
	  echo "== the test process died of signal $$((rc - 128)) (see the trace above); running the tests once more"; \
	  $(PY) -X faulthandler -m pytest -q tests || exit 1; \
	elif [ $$rc -ne 0 ]; then exit 1; fi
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

clean:
	rm -rf out dist wheels

# The Blender layer under older Blender builds: 4.2 LTS (legacy Action.fcurves) and 4.5 LTS
# (slotted Actions with the legacy proxy); 5.0 (slotted only) is the main venv. The install test
# stays on 5.0 (it needs the builder of the bpy it runs in). A run whose process dies of a signal
# (seen once on 4.2.23, a segfault inside tests/blender/test_bridge_roundtrip.py) is run once
# more and says so; a failing test fails at once.
COMPAT_VERSIONS := 4.2.23 4.5.4
test-compat: $(STAMP)
	@for v in $(COMPAT_VERSIONS); do \
	  PYTHON=$(PYTHON) BPY_VERSION=$$v bash tools/setup_venv.sh || exit 1; \
	  venv=.venv-bpy$$(echo $$v | cut -d. -f1-2 | tr -d .); \
	  echo "== Blender $$v ($$venv)"; \
	  $$venv/bin/python -X faulthandler -m pytest -q tests/blender --deselect tests/blender/test_install.py; rc=$$?; \
	  if [ $$rc -gt 128 ]; then \
	    echo "== Blender $$v: the test process died of signal $$((rc - 128)) (see the trace above); running the layer once more"; \
	    $$venv/bin/python -X faulthandler -m pytest -q tests/blender --deselect tests/blender/test_install.py || exit 1; \
	  elif [ $$rc -ne 0 ]; then exit 1; fi; \
	done
