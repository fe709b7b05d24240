# molding: the only two commands a user needs are `make reproduce` and `make test`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
NOTEBOOKS := $(sort $(wildcard notebooks/[0-9][0-9]-*.ipynb))
export PYDEVD_DISABLE_FILE_VALIDATION := 1

.PHONY: setup setup-browser setup-docs reproduce check-reproducible check-kernels test unit \
	notebooks-test nbval \
	lint lab docs test-browser browser-if-present bench ensemble clean

setup: $(STAMP)

$(STAMP): requirements.txt requirements-extra.txt requirements-nodeps.txt pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -r requirements.txt -r requirements-extra.txt
	$(BIN)/python -m pip install --quiet --no-deps -r requirements-nodeps.txt
	$(BIN)/python -m pip install --quiet --no-deps --no-build-isolation -e .
	# an optional IRI checker of jsonschema's format extra, unused by Jupyter's schemas, whose
	# import builds its parsers in every process that loads nbformat (README, Dependencies)
	$(BIN)/python -m pip uninstall --quiet --yes rfc3987-syntax
	touch $@

## Run every notebook headlessly (papermill, one per core; the longest of the last run first),
## writing results/ and figures/, then refresh the README's generated tables from results/.
reproduce: $(STAMP)
	$(BIN)/python -m molding.reporting.run_notebooks --timings $(VENV)/notebook-seconds.json $(NOTEBOOKS)
	$(BIN)/python -m molding.reporting.readme

## Run reproduce twice, each from a clean state (generated results/ and figures/ removed;
## results/bench.* and results/integrator_accuracy.* belong to `make bench`, results/ensemble/
## to `make ensemble`), and fail listing the hashes that differ.
KEEP = ! -name 'bench.*' ! -name 'integrator_accuracy.*' ! -path 'results/ensemble/*'
OUTPUTS = find results figures notebooks -type f $(KEEP) | sort | xargs sha256sum
CLEAN_OUTPUTS = find results figures -type f $(KEEP) -delete

check-reproducible: check-kernels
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

## The quick papermill runs (notebooks-test) under OpenBLAS's default kernel and under its oldest
## (OPENBLAS_CORETYPE=Prescott, one thread), the sha256 of every output compared: a committed
## output must not follow the BLAS kernel's last bits (x86-64 only; skipped elsewhere, saying why).
## notebooks-test's own run is the default-kernel run when the machine forces no kernel.
check-kernels: notebooks-test
	$(BIN)/python -m molding.reporting.kernel_check --reuse --output-dir $(VENV)/nbtest $(NOTEBOOKS)

## The test suite: lint, unit tests + doctests, quick papermill runs, nbval, the docs site, and
## the browser tests when Chromium is installed (`make setup-browser`; .ci/run installs it first).
test: lint unit notebooks-test check-kernels nbval docs browser-if-present

## MathJax for the docs site, from npm's registry (the site serves it itself: no CDN); `make docs`
## installs it when it is missing, and says how to get npm when that is missing.
MATHJAX_VERSION := 3.2.2
DOCS_STATIC := $(VENV)/docs-static
MATHJAX := $(DOCS_STATIC)/mathjax/tex-chtml.js
setup-docs: $(MATHJAX)

$(MATHJAX):
	@command -v npm > /dev/null || { echo "setup-docs: npm is missing: install Node.js and npm (as root: apt-get install -y npm)"; exit 1; }
	npm install --prefix $(VENV)/npm --no-save --no-audit --no-fund --loglevel=error mathjax@$(MATHJAX_VERSION)
	rm -rf $(DOCS_STATIC)/mathjax && mkdir -p $(DOCS_STATIC)
	cp -r $(VENV)/npm/node_modules/mathjax/es5 $(DOCS_STATIC)/mathjax

## The documentation site: Sphinx into docs/_build/html, from scratch each time (an incremental
## build would not repeat the warnings of unchanged pages), warnings as errors, nitpicky; then
## the README's links into the built site.
docs: $(STAMP) $(MATHJAX)
	rm -rf docs/_build docs/api/generated
	$(BIN)/sphinx-build -q -E -W --keep-going -n -j $(JOBS) -b html docs docs/_build/html
	$(BIN)/python -m molding.reporting.readme --links
	@echo "make docs: open docs/_build/html/index.html"

CHROMIUM := $(shell command -v chromium || command -v chromium-browser)

## Debian's Chromium for the browser test (Playwright's own browser download is not used).
setup-browser:
	@if [ -n "$(CHROMIUM)" ]; then echo "setup-browser: $(CHROMIUM) is installed"; \
	elif [ "$$(id -u)" = 0 ]; then apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium; \
	else echo "setup-browser: Chromium is missing; as root run: apt-get update && apt-get install -y chromium"; exit 1; fi

## JupyterLab in headless Chromium: every notebook renders, 10-explore's sliders work, saving
## an unchanged notebook changes nothing (one JupyterLab + Chromium per core, pytest-xdist); the
## built docs site (make docs) renders offline and its search works. Screenshots in .venv/browser/.
test-browser: $(STAMP)
	@if [ -z "$(CHROMIUM)" ]; then \
	  echo "test-browser: Chromium is not installed: run 'make setup-browser' (apt-get install chromium)"; exit 1; fi
	$(BIN)/python -m pytest -q -p no:cacheprovider -o addopts= -n $(JOBS) browser

browser-if-present:
	@if [ -n "$(CHROMIUM)" ]; then $(MAKE) --no-print-directory test-browser; \
	else echo; echo "!!! make test: Chromium is not installed, so the browser test did NOT run."; \
	echo "!!! Install it with 'make setup-browser' (apt-get install chromium), then run 'make test-browser'."; echo; fi

unit: $(STAMP)
	MPLBACKEND=Agg $(BIN)/python -m pytest -q -n $(JOBS) --dist loadfile tests molding

notebooks-test: $(STAMP)
	MPLBACKEND=Agg $(BIN)/python -m molding.reporting.run_notebooks --quick --output-dir $(VENV)/nbtest \
	  --timings $(VENV)/nbtest-seconds.json $(NOTEBOOKS)

## nbval on one worker per core (pytest-xdist; a notebook stays whole on one worker), the
## longest notebook first so that it does not run alone at the end.
JOBS := $(shell nproc 2>/dev/null || echo 1)
LONGEST := $(wildcard notebooks/13-*.ipynb)
NBVAL_ORDER := $(LONGEST) $(filter-out $(LONGEST),$(NOTEBOOKS))
nbval: $(STAMP)
	@if [ -n "$(NOTEBOOKS)" ]; then \
	  MOLDING_HEADLESS=1 MPLBACKEND=Agg $(BIN)/python -m pytest -q -p no:cacheprovider -n $(JOBS) --dist loadfile --nbval-lax --nbval-current-env --nbval-cell-timeout=900 $(NBVAL_ORDER); \
	else echo "nbval: no notebooks yet"; fi

## ruff, and import-linter's contracts in pyproject.toml (the layers, no import cycle, private
## modules stay private).
lint: $(STAMP)
	$(BIN)/ruff check molding tests notebooks benchmarks browser conftest.py
	$(BIN)/ruff format --check molding tests notebooks benchmarks browser conftest.py
	$(BIN)/lint-imports --no-cache

## JupyterLab on the notebooks (127.0.0.1; --allow-root when run as root; more flags in LAB_ARGS).
LAB_ARGS ?=
ROOT_FLAG := $(if $(filter 0,$(shell id -u)),--allow-root,)
lab: $(STAMP)
	@echo "make lab: open the http://127.0.0.1:...?token=... URL that JupyterLab prints below"
	$(BIN)/jupyter lab --ip 127.0.0.1 --no-browser $(ROOT_FLAG) $(LAB_ARGS) notebooks

## The ensemble of presses (data/presses/, results/ensemble/) on a Dask LocalCluster, one worker
## per core; resumable. ENSEMBLE_ARGS e.g. `--scheduler tcp://host:8786` or `--k 4`.
ENSEMBLE_ARGS ?=
ensemble: $(STAMP)
	$(BIN)/python -m molding.ensemble $(ENSEMBLE_ARGS)

bench: $(STAMP)
	$(BIN)/python benchmarks/bench.py
	$(BIN)/python -m molding.reporting.readme

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache build *.egg-info tests/__pycache__ docs/_build \
	  docs/api/generated docs/api/*.rst
	find molding -name __pycache__ -type d -prune -exec rm -rf {} +
