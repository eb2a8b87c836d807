# Two commands do everything on a fresh clone: `make plan` and `make test`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: plan test bench lint clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

plan: $(STAMP)
	$(BIN)/palplan plan cell/default.toml --out out

test: $(STAMP)
	$(BIN)/ruff check palplan tests
	$(BIN)/python -m pytest -q

bench: $(STAMP)
	$(BIN)/python -m palplan.bench --cell cell/default.toml --repeat 3 --out out

lint: $(STAMP)
	$(BIN)/ruff check palplan tests

clean:
	rm -rf out .pytest_cache
