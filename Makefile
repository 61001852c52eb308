# Set-up and the two front-door commands. `make venv` builds .venv from the pinned
# requirements.lock (reused while the lock and pyproject.toml are unchanged).
PYTHON ?= python3
VENV := .venv
UV_VERSION := 0.13.15
STAMP := $(VENV)/.installed
export MUJOCO_GL ?= egl

.PHONY: venv run quick test bench lock clean

venv: $(STAMP)

$(STAMP): requirements.lock pyproject.toml
	test -x $(VENV)/bin/python || $(PYTHON) -m venv $(VENV)
	$(VENV)/bin/python -m pip install --quiet --disable-pip-version-check uv==$(UV_VERSION)
	$(VENV)/bin/uv pip sync --python $(VENV)/bin/python requirements.lock
	$(VENV)/bin/uv pip install --python $(VENV)/bin/python --no-deps -e .
	touch $(STAMP)

# The main job (5 replicates per test and variant; resumable: rerun after an interruption).
run: venv
	$(VENV)/bin/testbed reproduce --out out/reproduce

# A first look: 2 replicates.
quick: venv
	$(VENV)/bin/testbed reproduce --quick --out out/reproduce_quick

# The test suite.
test: venv
	$(VENV)/bin/python -m pytest -q

bench: venv
	$(VENV)/bin/testbed bench plant --json out/bench_plant.json

# Re-resolve the pins (needs the package registry); commit the result.
lock:
	$(VENV)/bin/uv pip compile pyproject.toml --extra test --extra dask --extra gym -o requirements.lock --python-version 3.11

clean:
	rm -rf $(VENV) out build dist
