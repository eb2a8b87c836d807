# Two commands do everything on a fresh clone: `make plan` and `make test`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
THREE := node_modules/three/build/three.module.js

.PHONY: plan test bench bench-optimise variants clutter profile lint clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

# three.js for the replay page, from the npm registry, pinned by package-lock.json
$(THREE): package.json package-lock.json
	npm ci --silent --no-audit --no-fund
	touch $(THREE)

plan: $(STAMP) $(THREE)
	$(BIN)/palplan plan cell/default.toml --out out

test: $(STAMP) $(THREE)
	$(BIN)/ruff check palplan tests
	$(BIN)/python -m pytest -q

bench: $(STAMP)
	$(BIN)/python -m palplan.bench --cell cell/default.toml --repeat 3 --out out

# the same with the optimiser on (palplan plan --optimise): the default plan once, about two minutes
bench-optimise: $(STAMP)
	$(BIN)/python -m palplan.bench --cell cell/default.toml --repeat 1 --long-pallets 0 --clutter "" --optimise --out out/optimise

# the default cell and its variants (cell/variants.toml): durations and their total
variants: $(STAMP)
	$(BIN)/python -m palplan.bench.variants cell/variants.toml

# the default cell and the cluttered cells (cell/clutter_variants.toml): durations, planning stages
clutter: $(STAMP)
	$(BIN)/python -m palplan.bench.variants cell/clutter_variants.toml

# one plan of the default cell in one process (PALPLAN_WORKERS=1: the child's share shows too)
profile: $(STAMP) $(THREE)
	mkdir -p out
	PALPLAN_WORKERS=1 $(BIN)/pyinstrument -r html -o out/profile.html -m palplan plan cell/default.toml --out out
	@echo "wrote out/profile.html"

lint: $(STAMP)
	$(BIN)/ruff check palplan tests

clean:
	rm -rf out .pytest_cache
