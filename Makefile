# capturelab: two commands for a fresh clone.
#   make serve  - set up .venv, then run the playground on its default settings
#   make test   - set up .venv, lint, then run the whole test suite
#   make lint   - ruff check and ruff format --check on the whole tree, then the layer contracts (lint-imports)
PY      := .venv/bin/python
PIP     := .venv/bin/pip
STAMP   := .venv/.capturelab-installed

.PHONY: serve test lint setup bench clean-venv

$(STAMP): pyproject.toml
	test -x $(PY) || python3 -m venv .venv
	$(PIP) install -q --upgrade pip
	$(PIP) install -q torch==2.13.0
	$(PIP) install -q -e '.[test,ray]'
	touch $(STAMP)

setup: $(STAMP)

serve: $(STAMP)
	.venv/bin/capturelab serve

lint: $(STAMP)
	$(PY) -m ruff check .
	$(PY) -m ruff format --check .
	.venv/bin/lint-imports

test: lint
	bash .ci/ensure-chromium
	$(PY) -m pytest -q

bench: $(STAMP)
	$(PY) -m bench.env_throughput

clean-venv:
	rm -rf .venv
