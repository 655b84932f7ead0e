# The two set-up commands of the README: `make demo` and `make test`.
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp

.PHONY: venv demo test lint format bench clean

$(STAMP): pyproject.toml
	@test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[test]'
	@touch $(STAMP)

venv: $(STAMP)

demo: $(STAMP)
	@for c in configs/*.yaml; do echo "== vacts point $$c"; $(VENV)/bin/vacts point $$c || exit 1; done

test: $(STAMP)
	$(PY) -m ruff check vacts_design tests benchmarks
	$(PY) -m ruff format --check vacts_design tests benchmarks
	$(PY) -m pytest -q

lint: $(STAMP)
	$(PY) -m ruff check vacts_design tests benchmarks

format: $(STAMP)
	$(PY) -m ruff format vacts_design tests benchmarks
	$(PY) -m ruff check --fix vacts_design tests benchmarks

clean:
	rm -rf $(VENV) build *.egg-info
