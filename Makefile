# heaparchive: `make demo` and `make test` each create the environment when missing.
# `make demo` installs what the tool needs (runtime dependencies); `make test` adds the test extras.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-stamp
DEV    := $(VENV)/.dev-stamp
DEMO   ?= demo-out

.PHONY: env demo test test-fast bench clean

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

test: $(DEV)
	$(PY) -m pytest -n 2 -q

test-fast: $(DEV)
	$(PY) -m pytest -n 2 -q -m "not slow"

bench: $(STAMP)
	$(VENV)/bin/heaparchive bench --out bench-out

clean:
	rm -rf $(VENV) $(DEMO) bench-out .pytest_cache
