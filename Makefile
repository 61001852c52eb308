# Set-up and the two front-door commands. `make venv` builds .venv from the pinned
# requirements.lock (reused while the lock and pyproject.toml are unchanged).
PYTHON ?= python3
VENV := .venv
UV_VERSION := 0.13.15
STAMP := $(VENV)/.installed
export MUJOCO_GL ?= egl

.PHONY: venv run quick test bench lock clean

venv: $(STAMP)

# Bytecode is compiled at install time (--compile-bytecode, compileall): where the
# environment sets PYTHONDONTWRITEBYTECODE, every process would otherwise compile every
# module it imports (measured: 3.1 s -> 1.0 s to import the loop's modules).
$(STAMP): requirements.lock pyproject.toml Makefile
	test -x $(VENV)/bin/python || $(PYTHON) -m venv $(VENV)
	$(VENV)/bin/python -m pip install --quiet --disable-pip-version-check uv==$(UV_VERSION)
	$(VENV)/bin/uv pip sync --compile-bytecode --python $(VENV)/bin/python requirements.lock
	$(VENV)/bin/uv pip install --python $(VENV)/bin/python --no-deps -e .
	$(VENV)/bin/python -m compileall -q testbed controllers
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
