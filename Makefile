# wheatcopter — newcomer's path: `make demo` (set up + run the main job), `make test` (set up + test).
# Every target creates .venv and installs on first use; re-running is cheap (stamp files).
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
PIP    := $(PY) -m pip
STAMP_BASE   := $(VENV)/.stamp-base
STAMP_VISION := $(VENV)/.stamp-vision
# GoPro's SDK (the `gopro` extra) pins packaging/protobuf/rich/bleak below what the main venv has:
# it gets its own venv, where `--camera gopro` runs and tests/gopro_sdk are run.
GOPRO_VENV  := .venv-gopro
GOPRO_PY    := $(GOPRO_VENV)/bin/python
STAMP_GOPRO := $(GOPRO_VENV)/.stamp-gopro
OUT ?= out

.PHONY: demo test lint bench reproduce setup setup-vision setup-gopro clean

setup: $(STAMP_BASE)
setup-vision: $(STAMP_VISION)
setup-gopro: $(STAMP_GOPRO)

$(STAMP_BASE): pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PIP) install -q --upgrade pip wheel setuptools
	$(PIP) install -q -e '.[dev]'
	# MAVProxy (a test peer only) pins the GUI opencv-python; install it without dependencies so
	# it never replaces opencv-python-headless. Its runtime needs are pymavlink, pyserial, lxml.
	$(PIP) install -q --no-deps 'MAVProxy>=1.8.70' && $(PIP) install -q pyserial lxml
	@touch $@

# torch/torchvision first, by exact version, so pip takes the wheels that lie on this disk.
$(STAMP_VISION): $(STAMP_BASE) pyproject.toml
	$(PIP) install -q torch==2.14.1 torchvision==0.29.1
	$(PIP) install -q -e '.[vision,dev,scale]'
	# SAHI (only for `python -m tools.reports.count_evaluate`'s slicer comparison) pins the GUI
	# opencv-python: install it without dependencies, plus its two pure-Python needs.
	$(PIP) install -q --no-deps 'sahi>=0.12.8' && $(PIP) install -q click fire
	@touch $@

# The project with the `gopro` extra (open-gopro==0.22.0) and the test runner, nothing else: pip
# resolves it without conflict (pip check). tests/capture/test_gopro_sdk_suite.py runs tests/gopro_sdk here.
$(STAMP_GOPRO): pyproject.toml
	@test -x $(GOPRO_PY) || $(PYTHON) -m venv $(GOPRO_VENV)
	$(GOPRO_PY) -m pip install -q --upgrade pip wheel setuptools
	$(GOPRO_PY) -m pip install -q -e '.[gopro]' 'pytest>=8' 'pytest-xdist>=3.5'
	$(GOPRO_PY) -m pip check
	@touch $@

# The field workflow (docs/demo.md): plan the thesis field, fly it on `sitl run` with `survey fly`,
# count synthetic samples of each photo through `survey serve`, yield with its 95 % interval, map.
demo: $(STAMP_VISION)
	$(PY) -m survey.field_demo --out $(OUT)/demo

# The flight core alone: Table 6.1's square wave on the full plant with the STSMC, plotted.
.PHONY: demo-flight
demo-flight: $(STAMP_BASE)
	$(PY) -m flightcore.cli sim --trajectory square --controller stsmc --plant full --progress --plot $(OUT)/demo-flight

# Yield chain on synthetic photos with the shipped detector (survey/models/): counts, yield.
.PHONY: demo-yield
demo-yield: $(STAMP_VISION)
	$(PY) -m tools.demo.yield_demo --out $(OUT)/yield-demo

# The house rules, executable (CI runs them through `make test`): ruff lint and format (rules in
# pyproject's [tool.ruff]), the layer contracts of docs/architecture.md (lint-imports,
# [tool.importlinter]; tests/test_import_contracts.py covers imports by name), mypy ([tool.mypy]:
# strict on flightcore and mavlink_bridge). One line per tool;
# each must pass. The same tools run as pre-commit hooks (.pre-commit-config.yaml).
lint: $(STAMP_VISION)
	$(PY) -m ruff check .
	$(PY) -m ruff format --check .
	$(VENV)/bin/lint-imports
	$(PY) -m mypy

test: $(STAMP_VISION) $(STAMP_GOPRO) lint
	$(PY) -m pytest -n 2 -q

# Flight core and per-package sections, the flight core before/after its compiled kernels
# (benchmarks/flight_core.py, side by side), `sitl run` on the EKF before/after its kernels and
# the parts of its tick (benchmarks/sitl_run.py --compare), then the scale-out engines
# (benchmarks/scale.py: sweep flights/min and batch-counting images/s, serial vs Ray, peak memory).
bench: $(STAMP_VISION)
	$(PY) -m benchmarks.suite
	$(PY) -m benchmarks.flight_core
	$(PY) -m benchmarks.sitl_run --compare
	$(PY) -m benchmarks.scale

# docs/reproduction.md: the EKF flights of `sitl run` first (JSON), then every flight-core flight,
# then its robustness section (a 4-controller Monte-Carlo sweep, >= 200 flights each, resumable in
# out/robustness): ROBUSTNESS_ARGS="--engine ray" after `make setup-vision`.
ROBUSTNESS_ARGS ?=
reproduce: $(STAMP_BASE)
	$(PY) -m tools.reports.controller_report --jobs 4 --out docs/reproduction_ekf.json
	$(PY) -m tools.reports.reproduce --ekf docs/reproduction_ekf.json
	$(PY) -m tools.reports.robustness $(ROBUSTNESS_ARGS)

clean:
	rm -rf $(VENV) $(GOPRO_VENV) $(OUT) .pytest_cache
