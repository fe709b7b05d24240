# molding: the only two commands a user needs are `make reproduce` and `make test`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
NOTEBOOKS := $(sort $(wildcard notebooks/[0-9][0-9]-*.ipynb))
export PYDEVD_DISABLE_FILE_VALIDATION := 1

.PHONY: setup reproduce check-reproducible test unit notebooks-test nbval lint lab bench clean

setup: $(STAMP)

$(STAMP): requirements.txt requirements-extra.txt pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -r requirements.txt -r requirements-extra.txt
	$(BIN)/python -m pip install --quiet --no-deps -e .
	touch $@

## Run every notebook headlessly (papermill, one per core), writing results/ and figures/,
## then refresh the README's generated tables from results/.
reproduce: $(STAMP)
	$(BIN)/python -m molding.run_notebooks $(NOTEBOOKS)
	$(BIN)/python -m molding.readme

## Run reproduce twice, each from a clean state (generated results/ and figures/ removed;
## results/bench.* and results/integrator_accuracy.* belong to `make bench`), and fail listing
## the hashes that differ.
OUTPUTS = find results figures notebooks -type f ! -name 'bench.*' ! -name 'integrator_accuracy.*' | sort | xargs sha256sum
CLEAN_OUTPUTS = find results figures -type f ! -name 'bench.*' ! -name 'integrator_accuracy.*' -delete

check-reproducible: $(STAMP)
	$(CLEAN_OUTPUTS)
	$(MAKE) --no-print-directory reproduce
	$(OUTPUTS) > $(VENV)/hash1
	$(CLEAN_OUTPUTS)
	$(MAKE) --no-print-directory reproduce
	$(OUTPUTS) > $(VENV)/hash2
	@if diff $(VENV)/hash1 $(VENV)/hash2 > $(VENV)/hash.diff; then \
	  echo "check-reproducible: bit-identical ($$(wc -l < $(VENV)/hash1) files)"; \
	else echo "check-reproducible: files differ (first run <, second run >):"; \
	  cat $(VENV)/hash.diff; exit 1; fi

## The test suite: lint, unit tests + doctests, quick papermill runs, nbval.
test: lint unit notebooks-test nbval

unit: $(STAMP)
	MPLBACKEND=Agg $(BIN)/python -m pytest -q tests molding

notebooks-test: $(STAMP)
	MPLBACKEND=Agg $(BIN)/python -m molding.run_notebooks --quick --output-dir $(VENV)/nbtest $(NOTEBOOKS)

nbval: $(STAMP)
	@if [ -n "$(NOTEBOOKS)" ]; then \
	  MPLBACKEND=Agg $(BIN)/python -m pytest -q -p no:cacheprovider --nbval-lax --nbval-current-env --nbval-cell-timeout=900 $(NOTEBOOKS); \
	else echo "nbval: no notebooks yet"; fi

lint: $(STAMP)
	$(BIN)/ruff check molding tests notebooks benchmarks
	$(BIN)/ruff format --check molding tests notebooks benchmarks

lab: $(STAMP)
	$(BIN)/jupyter lab notebooks

bench: $(STAMP)
	$(BIN)/python benchmarks/bench.py
	$(BIN)/python -m molding.readme

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache build *.egg-info molding/__pycache__ tests/__pycache__
