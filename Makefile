# `make run` and `make test` work on a fresh clone: they create .venv themselves.
# The venv's interpreter: the system's /usr/bin/python3 where it is 3.11 or newer and can make a venv, else the
# first python3 on PATH; `make PYTHON=...` picks another (then `rm -rf .venv`: an existing venv is kept).
# Interpreter builds differ in speed, not in results: Debian's (a static binary) ran a lamp run about 1.1x
# faster than pyenv's default build (libpython shared, no --enable-optimizations), which comes first on this
# machine's PATH, with every result file the same bytes (`bench/lamp.py --before-python` measures the two).
SYSTEM_PYTHON := $(shell /usr/bin/python3 -c 'import sys, ensurepip, venv; print(sys.executable) if sys.version_info >= (3, 11) else None' 2>/dev/null)
PYTHON ?= $(or $(SYSTEM_PYTHON),python3)
VENV := .venv
BIN := $(VENV)/bin
OUT ?= results/lamp_small

.PHONY: run test chromium bench profile calibrate docs lint clean clean-kernels

$(BIN)/python:
	@echo "creating $(VENV) with $(PYTHON) ($$($(PYTHON) -c 'import sys; print(sys.version.split()[0])'))"
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(VENV)/.installed: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $@

run: $(VENV)/.installed
	$(BIN)/testbed run runs/experiments/lamp_small.toml --out $(OUT)
	$(BIN)/testbed plot $(OUT) --out $(OUT)/schemes.png
	$(BIN)/testbed render $(OUT) --run 0000 --out $(OUT)/trajectories.png

test: $(VENV)/.installed chromium
	$(BIN)/ruff check .
	$(BIN)/python -m pytest -q -n auto

bench: $(VENV)/.installed
	$(BIN)/python bench/kernel.py
	$(BIN)/python bench/radio.py
	$(BIN)/python bench/tracker.py
	$(BIN)/python bench/lamp.py
	$(BIN)/python bench/live.py
	$(BIN)/python bench/sweep.py
	$(BIN)/python bench/scale.py
	$(BIN)/python bench/view.py

# The browser tests (tests/test_view.py) drive Debian's chromium through Playwright (Playwright's own browser
# download is not reachable here): installed with apt when there is none and TESTBED_CHROMIUM names no other.
# Without apt (not Debian), it says so and the browser tests fail with the same advice.
chromium:
	@command -v chromium >/dev/null || [ -n "$${TESTBED_CHROMIUM:-}" ] || { \
	    command -v apt-get >/dev/null || { echo "no chromium and no apt-get: install a Chromium and set" \
	        "TESTBED_CHROMIUM to its binary, or the browser tests (tests/test_view.py) fail"; exit 0; }; \
	    if [ "$$(id -u)" = 0 ]; then sudo=; else sudo=sudo; fi; \
	    echo "installing Debian's chromium for the browser tests"; \
	    $$sudo apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$sudo apt-get install -y -qq chromium >/dev/null; }

calibrate: $(VENV)/.installed
	$(BIN)/testbed radio calibrate --runs 100 --work results/radio_calibration

docs: $(VENV)/.installed
	$(BIN)/python -m runs.data_dictionary

profile: $(VENV)/.installed
	$(BIN)/python -m pip install --quiet -e '.[profile]'
	$(BIN)/python bench/profile.py

lint: $(VENV)/.installed
	$(BIN)/ruff check .

clean: clean-kernels
	rm -rf $(VENV) results

# numba keys a cached kernel on its own file's source, not on the kernels it calls: after editing a kernel
# that another one calls (a sweep, a table lookup, the drive step), delete the cached copies.
clean-kernels:
	find . -path ./.venv -prune -o -name '*.nb[ci]' -print | xargs -r rm -f
