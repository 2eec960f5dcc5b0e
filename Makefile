# Everything a fresh machine needs: `make run` and `make test` create .venv themselves.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
# Where `make run` listens: `make run PORT=8080 HOST=0.0.0.0` (passed to `sidebands serve`).
HOST ?= 127.0.0.1
PORT ?= 8000

.PHONY: install run demo test test-container bench bench-populations lint figures clean

install: $(STAMP)

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[all]'
	touch $(STAMP)

# The HTTP service on $(HOST):$(PORT) with the bundled example (it prints the page and a curl line).
run: install
	$(VENV)/bin/sidebands serve --host '$(HOST)' --port '$(PORT)'

demo: install
	$(VENV)/bin/sidebands demo

test: install
	$(VENV)/bin/lint-imports --no-cache
	$(PY) -m pytest -q

bench: install
	$(PY) bench/simulate.py
	$(PY) bench/constraint.py
	$(PY) bench/recordings.py
	$(PY) bench/diagnose.py
	$(PY) bench/attribution.py
	$(PY) bench/long_records.py
	$(PY) bench/long_report.py
	$(PY) bench/dataset.py
	$(MAKE) bench-populations

# Every population of the three generators, diagnosed, scored and calibrated (bench/populations.sh;
# POPULATIONS_DIR, SEED, WORKERS, SCALE=0.25 for a quick look): figures into docs/benchmarks.md
# and the README.
POPULATIONS_DIR ?= /tmp/sidebands-populations
SEED ?= 2026
WORKERS ?= 2
SCALE ?= 1
bench-populations: install
	POPULATIONS_DIR='$(POPULATIONS_DIR)' SEED='$(SEED)' WORKERS='$(WORKERS)' SCALE='$(SCALE)' \
		bash bench/populations.sh

lint: install
	$(VENV)/bin/ruff check .
	$(VENV)/bin/lint-imports --no-cache

figures: install
	$(PY) examples/paper/render_figures.py examples/paper docs/figures

clean:
	rm -rf $(VENV) .pytest_cache build *.egg-info

# test-container: build the image with podman (needs root) and test it: lint, health, a diagnosis, lock-down
.PHONY: test-container
test-container: install
	bash docker/smoke.sh
