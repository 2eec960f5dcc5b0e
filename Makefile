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

# Populations of the three generators (bench/populations.py), diagnosed, scored and calibrated
# (bench/calibrate.py: fitted on own + independent, checked on blind); figures into
# docs/benchmarks.md. Sizes: make bench-populations OWN=200 INDEPENDENT=200 BLIND=200 WORKERS=2
OWN ?= 40
INDEPENDENT ?= 40
BLIND ?= 40
WORKERS ?= 2
BLIND_POPULATION ?= mixed
RELATIONS ?= none
SEED ?= 20240611
POPULATIONS_DIR ?= /tmp/sidebands-populations
bench-populations: install
	@start=$$(date +%s); set -e; \
	$(PY) bench/populations.py make --generator own --population mixed --seed $(SEED) \
		--count $(OWN) --workers $(WORKERS) -o $(POPULATIONS_DIR)/own-$(SEED)-$(OWN); \
	$(PY) bench/populations.py make --generator independent --population mixed --seed $(SEED) \
		--count $(INDEPENDENT) --workers $(WORKERS) -o $(POPULATIONS_DIR)/independent-$(SEED)-$(INDEPENDENT); \
	$(PY) bench/populations.py make --generator blind --population $(BLIND_POPULATION) --seed $(SEED) \
		--count $(BLIND) --workers $(WORKERS) -o $(POPULATIONS_DIR)/blind-$(SEED)-$(BLIND); \
	for d in own-$(SEED)-$(OWN) independent-$(SEED)-$(INDEPENDENT) blind-$(SEED)-$(BLIND); do \
		$(PY) bench/populations.py run $(POPULATIONS_DIR)/$$d --workers $(WORKERS) \
		--relations $(RELATIONS); done; \
	$(PY) bench/populations.py score $(POPULATIONS_DIR)/own-$(SEED)-$(OWN) \
		$(POPULATIONS_DIR)/independent-$(SEED)-$(INDEPENDENT) $(POPULATIONS_DIR)/blind-$(SEED)-$(BLIND) --write-docs; \
	$(PY) bench/calibrate.py --fit $(POPULATIONS_DIR)/own-$(SEED)-$(OWN) \
		$(POPULATIONS_DIR)/independent-$(SEED)-$(INDEPENDENT) --check $(POPULATIONS_DIR)/blind-$(SEED)-$(BLIND) --write-docs; \
	echo "bench-populations: $$(( $$(date +%s) - start )) s in total"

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
