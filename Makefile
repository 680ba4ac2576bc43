# impedance_gym: set-up, tests and the demonstration.
#
#   make demo      build .venv if needed, then evaluate the shipped UnitMass-v1 agents against fixed gains (replaces runs/demo/)
#   make report-screenshot   headless-Chromium screenshot of runs/demo/report.html -> runs/demo/report.png
#   make test      build .venv if needed, then ruff and the fast test tier (pytest -n 2 -m "not slow")
#   make test-all  the fast tier, then the slow tier (learning tests, long fuzzing, CLI subprocess runs, Ray)
#
# Variables: PYTHON (interpreter that creates .venv, default python3), VENV, EXTRAS, MUJOCO_GL.

SHELL := /bin/bash
.DEFAULT_GOAL := help

PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
EXTRAS ?= test,eval,zoo
PYTEST_WORKERS ?= 2

# Offscreen rendering without a GPU: MUJOCO_GL=osmesa, with libosmesa6 (`make system-deps`); egl fails on
# CPU-only machines. Exported only when libOSMesa is installed: without it, MUJOCO_GL=osmesa in the
# environment makes `import robosuite` fail even when nothing renders. A MUJOCO_GL you set wins.
ifeq ($(origin MUJOCO_GL),undefined)
ifneq ($(shell ldconfig -p 2>/dev/null | grep -c 'libOSMesa\.so'),0)
export MUJOCO_GL := osmesa
endif
endif

STAMP := $(VENV)/.impedance_gym-installed
RAY_STAMP := $(VENV)/.impedance_gym-installed-ray

.PHONY: help venv venv-ray system-deps test test-slow test-all lint demo report-screenshot bench clean distclean

help:
	@echo "MUJOCO_GL=$${MUJOCO_GL:-<unset: libOSMesa missing, see make system-deps>}"
	@echo "make demo         shipped UnitMass-v1 agents against fixed gains -> runs/demo/report.html (replaces runs/demo)"
	@echo "make report-screenshot  runs/demo/report.html in headless Chromium -> runs/demo/report.png"
	@echo "make test         ruff check + the fast test tier, pytest -n $(PYTEST_WORKERS) -m 'not slow' (creates .venv first)"
	@echo "make test-all     make test, then the slow tier (make test-slow: learning, fuzzing, CLI runs, Ray launcher)"
	@echo "make bench        cost of one evaluation of the law vs one mj_step"
	@echo "make lint         ruff check and ruff format --check"
	@echo "make venv         .venv with the package (editable) and extras [$(EXTRAS)]; no-op when up to date"
	@echo "make venv-ray     same, plus the ray extra"
	@echo "make system-deps  apt-get install libosmesa6 for offscreen rendering, if missing (needs root)"
	@echo "make clean        remove caches and runs/; make distclean also removes .venv"

# One pip call for the package and all its extras: installing packages one at a time
# later re-resolved numpy to 2.x and broke mink and pinocchio (docs/dependencies.md).
$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install -e ".[$(EXTRAS)]"
	$(BIN)/impedance-gym compile  # numba's on-disk cache of the compiled kernels (else the first env step pays ~40 s)
	@touch $@

venv: $(STAMP)

$(RAY_STAMP): $(STAMP)
	$(BIN)/python -m pip install -e ".[$(EXTRAS),ray]"
	@touch $@

venv-ray: $(RAY_STAMP)

# Harmless when the library is present; warns (does not fail) when it cannot install.
system-deps:
	@if ldconfig -p 2>/dev/null | grep -q 'libOSMesa\.so'; then \
		echo "system-deps: libOSMesa present"; \
	elif ! command -v apt-get >/dev/null; then \
		echo "system-deps: warning: no apt-get; install OSMesa yourself for MUJOCO_GL=osmesa rendering" >&2; \
	elif [ "$$(id -u)" = 0 ]; then \
		apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libosmesa6; \
	elif command -v sudo >/dev/null && sudo -n true 2>/dev/null; then \
		sudo apt-get update -qq && sudo DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libosmesa6; \
	else \
		echo "system-deps: warning: libosmesa6 missing and no root; rendering will not work" >&2; \
	fi

# --rootdir=tests: the checkout's root is the package (it has an __init__.py), and pytest imports a package's
# __init__.py under its folder's name; a clone in a folder whose name is no module name (mktemp's tmp.XXXX)
# then failed every test at collection. Rooted at tests/, nothing above it is collected.
PYTEST := $(BIN)/pytest --rootdir=tests

test: venv system-deps
	$(BIN)/ruff check .
	$(PYTEST) -q -n $(PYTEST_WORKERS) -m "not slow"

# The slow tier needs the ray extra: its Ray launcher test runs two small jobs on a local Ray instance.
test-slow: venv-ray system-deps
	IMPEDANCE_GYM_REQUIRE_RAY=1 $(PYTEST) -q -n $(PYTEST_WORKERS) -m slow

test-all: test test-slow

lint: venv
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

# make demo is asked for by name, so it replaces runs/demo (say so; the CLI itself refuses without --overwrite).
demo: venv system-deps
	@if [ -e runs/demo/results.json ]; then echo "make demo: replacing the run in runs/demo"; fi
	$(BIN)/impedance-gym demo --out runs/demo --overwrite

# Renders the report as a browser does (Debian: apt-get install chromium). REPORT and SHOT pick other files.
REPORT ?= runs/demo/report.html
SHOT ?= $(basename $(REPORT)).png
CHROMIUM ?= $(shell command -v chromium || command -v chromium-browser || command -v google-chrome)
report-screenshot:
	@test -f $(REPORT) || { echo "report-screenshot: no $(REPORT); run make demo first" >&2; exit 2; }
	@test -n "$(CHROMIUM)" || { echo "report-screenshot: no chromium (apt-get install chromium)" >&2; exit 2; }
	@profile=$$(mktemp -d) && "$(CHROMIUM)" --headless --no-sandbox --disable-gpu --disable-background-networking \
		--disable-component-update --disable-sync --no-first-run --user-data-dir=$$profile \
		--screenshot=$(abspath $(SHOT)) --window-size=1280,2000 file://$(abspath $(REPORT)) 2>/dev/null; \
		status=$$?; rm -rf $$profile; test $$status = 0 && echo "report-screenshot: $(SHOT)"

bench: venv
	$(BIN)/impedance-gym bench --controller

clean:
	rm -rf runs build .pytest_cache .ruff_cache
	find . -path ./$(VENV) -prune -o -name __pycache__ -type d -prune -exec rm -rf {} +

distclean: clean
	rm -rf $(VENV) *.egg-info
