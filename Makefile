# Set-up and checks. `make demo` and `make test` are all a fresh machine needs.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-stamp
KERNELS_STAMP := $(VENV)/.kernels-stamp
EXTRAS ?= dev
# The kernel sources hashed into the AOT extension (posture.jit.SOURCES).
KERNEL_SOURCES := posture/jit.py posture/aot.py posture/solvers/projection/kernels.py \
	posture/obstacles/kernels.py posture/solvers/first_order.py

.PHONY: demo test lint format clean install kernels kernels-jit browser

# Debian's chromium drives the viewer's browser tests (Playwright with executable_path);
# the project installs it, CI starts from a clean machine.
CHROMIUM := /usr/bin/chromium

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[$(EXTRAS)]"
	touch $(STAMP)

# The kernels compiled ahead of time into posture/_kernels*.so (numba.pycc, a few minutes),
# checked by a test solve; rebuilt when a kernel source changes. If the build fails the
# JIT cache is warmed instead. Then the bytecode of the package. docs/design/start.md.
$(KERNELS_STAMP): $(KERNEL_SOURCES) | $(STAMP)
	$(BIN)/python -m posture.solvers.projection
	$(BIN)/python -m compileall -q posture
	touch $(KERNELS_STAMP)

install: $(STAMP) $(KERNELS_STAMP)

kernels: $(STAMP)
	$(BIN)/python -m posture.solvers.projection
	$(BIN)/python -m compileall -q posture
	touch $(KERNELS_STAMP)

# The JIT cache only (numba compiles the kernels a solve uses, cached on disk).
kernels-jit: $(STAMP)
	$(BIN)/python -m posture.solvers.projection --jit

demo: install
	$(BIN)/posture solve reach_right_hand

$(CHROMIUM):
	@if [ "$$(id -u)" = 0 ]; then SUDO=; else SUDO="sudo -n"; fi; \
	( $$SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq \
	    chromium >/dev/null ) || echo "warning: could not install chromium; browser tests skip"

browser: $(CHROMIUM)

test: install $(CHROMIUM)
	$(BIN)/python -m pytest -q

lint: $(STAMP)
	$(BIN)/ruff format --check .
	$(BIN)/ruff check .

format: $(STAMP)
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

clean:
	rm -rf $(VENV) build dist *.egg-info .pytest_cache .ruff_cache posture/_kernels.*
