# The two set-up commands of the README: `make demo` and `make test`.
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp

.PHONY: venv demo test lint format bench clean

$(STAMP): pyproject.toml
	@test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[test]'
	$(PY) -c "from vacts_design._kernels import warmup; warmup()"
	@touch $(STAMP)

venv: $(STAMP)

demo: $(STAMP)
	@echo "== vacts point configs/vacts_table2.yaml"; $(VENV)/bin/vacts point configs/vacts_table2.yaml
	@for s in studies/*.yaml; do echo "== vacts run $$s"; $(VENV)/bin/vacts run $$s --jobs 2 -q || exit 1; done
	@echo; echo "Reports (open in a browser):"; ls -1 $(CURDIR)/results/*/report.html

bench: $(STAMP)
	$(PY) benchmarks/run.py $(BENCH_ARGS)

test: $(STAMP)
	$(PY) -m ruff check .
	$(PY) -m ruff format --check .
	$(PY) -m pytest -q

lint: $(STAMP)
	$(PY) -m ruff check .

format: $(STAMP)
	$(PY) -m ruff format .
	$(PY) -m ruff check --fix .

clean:
	rm -rf $(VENV) build *.egg-info
