# capturelab: two commands for a fresh clone.
#   make serve  - set up .venv, then run the playground on its default settings
#   make test   - set up .venv, lint, then run the whole test suite (on two cores, pytest-xdist)
#   make test-fast - lint, then the unit, physics and API tests (no browser, no Ray, nothing slow)
#   make lint   - ruff check and ruff format --check on the whole tree, then the layer contracts (lint-imports)
PY      := .venv/bin/python
PIP     := .venv/bin/pip
STAMP   := .venv/.capturelab-installed
# make test's pytest-xdist workers: one per core, at most two (the suite is sized for a 2-core machine).
TEST_JOBS ?= $(shell n=$$(nproc 2>/dev/null || echo 1); [ $$n -gt 2 ] && n=2; echo $$n)

.PHONY: serve test test-fast lint setup bench clean-venv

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
	$(PY) -m pytest -q -n $(TEST_JOBS) --dist loadgroup

# The markers are registered in pyproject.toml: browser (real Chromium), ray (real Ray), slow (> ~5 s or training).
test-fast: lint
	$(PY) -m pytest -q -m "not browser and not ray and not slow"

bench: $(STAMP)
	$(PY) -m bench.env_throughput

clean-venv:
	rm -rf .venv
