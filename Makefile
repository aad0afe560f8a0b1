# The two commands a newcomer needs: `make reproduce` and `make test`.
# Each creates .venv when it is missing and installs the project into it.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: test reproduce figures bench check lint clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e ".[test]"
	touch $(STAMP)

install: $(STAMP)

test: $(STAMP)
	$(BIN)/python -m pytest -q -n auto --durations=15
	$(BIN)/heatsim check

reproduce: $(STAMP)
	$(BIN)/heatsim reproduce --workers 2

figures: $(STAMP)
	$(BIN)/heatsim figures

bench: $(STAMP)
	$(BIN)/heatsim bench

check: $(STAMP)
	$(BIN)/heatsim check

lint: $(STAMP)
	$(BIN)/python -m pip install --quiet ruff
	$(BIN)/ruff check heatsim reference_fem experiments paper_figures tests

clean:
	rm -rf $(VENV) build *.egg-info
