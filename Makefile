# molding: the only two commands a user needs are `make reproduce` and `make test`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
NOTEBOOKS := $(sort $(wildcard notebooks/[0-9][0-9]-*.ipynb))
export PYDEVD_DISABLE_FILE_VALIDATION := 1

.PHONY: setup reproduce check-reproducible test unit notebooks-test nbval lint lab bench clean

setup: $(STAMP)

$(STAMP): requirements.txt pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -r requirements.txt
	$(BIN)/python -m pip install --quiet --no-deps -e .
	touch $@

## Run every notebook headlessly (papermill), writing results/ and figures/.
reproduce: $(STAMP)
	$(BIN)/python -m molding.run_notebooks $(NOTEBOOKS)

## Run reproduce twice and fail (listing the hashes) if any output differs.
check-reproducible: $(STAMP)
	$(MAKE) --no-print-directory reproduce
	find results figures notebooks -type f | sort | xargs sha256sum > $(VENV)/hash1
	$(MAKE) --no-print-directory reproduce
	find results figures notebooks -type f | sort | xargs sha256sum > $(VENV)/hash2
	diff $(VENV)/hash1 $(VENV)/hash2 && echo "check-reproducible: bit-identical"

## The test suite: lint, unit tests + doctests, quick papermill runs, nbval.
test: lint unit notebooks-test nbval

unit: $(STAMP)
	MPLBACKEND=Agg $(BIN)/python -m pytest -q tests molding

notebooks-test: $(STAMP)
	MPLBACKEND=Agg $(BIN)/python -m molding.run_notebooks --quick --output-dir $(VENV)/nbtest $(NOTEBOOKS)

nbval: $(STAMP)
	@if [ -n "$(NOTEBOOKS)" ]; then \
	  MPLBACKEND=Agg $(BIN)/python -m pytest -q -p no:cacheprovider --nbval-lax --nbval-current-env $(NOTEBOOKS); \
	else echo "nbval: no notebooks yet"; fi

lint: $(STAMP)
	$(BIN)/ruff check molding tests notebooks benchmarks
	$(BIN)/ruff format --check molding tests notebooks benchmarks

lab: $(STAMP)
	$(BIN)/jupyter lab notebooks

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_machine.py

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache build *.egg-info molding/__pycache__ tests/__pycache__
