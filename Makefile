# heaparchive: `make demo` and `make test` each create the environment when missing.
# `make demo` installs what the tool needs (runtime dependencies); `make test` adds the test extras.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-stamp
DEV    := $(VENV)/.dev-stamp
DEMO   ?= demo-out

.PHONY: env demo test test-fast test-docs bench clean

env: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e .
	touch $(STAMP)

$(DEV): $(STAMP)
	$(PY) -m pip install --quiet -e ".[dev]"
	touch $(DEV)

demo: $(STAMP)
	$(PY) -m heaparchive.demo $(DEMO)

# every test but the doc-command ones (marker `docs`: each sh block of README.md and docs/*.md, 7-8 min on
# 2 cores), which `make test-docs` runs; .ci/run runs both
test: $(DEV)
	$(PY) -m pytest -n 2 -q -m "not docs"

test-fast: $(DEV)
	$(PY) -m pytest -n 2 -q -m "not slow and not docs"

test-docs: $(DEV)
	$(PY) -m pytest -n 2 -q -m docs

bench: $(STAMP)
	$(VENV)/bin/heaparchive bench --out bench-out

clean:
	rm -rf $(VENV) $(DEMO) bench-out .pytest_cache
