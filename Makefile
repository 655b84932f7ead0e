# The two set-up commands of the README: `make demo` and `make test`.
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp

.PHONY: venv demo test lint format bench clean

# the kernels ahead of time (vacts_design/kernels/_aot_*.so; built again when their sources change)
KERNELS := $(VENV)/.kernels-stamp
KERNEL_SOURCES := $(wildcard vacts_design/kernels/*.py)

$(STAMP): pyproject.toml
	@test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[test]'
	VACTS_KERNELS=jit $(PY) -c "from vacts_design.model.pipeline import warmup; warmup()"
	@touch $(STAMP)

$(KERNELS): $(STAMP) $(KERNEL_SOURCES)
	$(PY) -m vacts_design.kernels.aot
	@touch $(KERNELS)

# the package's bytecode, written even where PYTHONDONTWRITEBYTECODE is set (compiling
# the sources at every start costs a `vacts` command ~70 ms); written again when they change
BYTECODE := $(VENV)/.bytecode-stamp
$(BYTECODE): $(STAMP) $(wildcard vacts_design/*.py vacts_design/*/*.py)
	$(PY) -m compileall -q vacts_design
	@touch $(BYTECODE)

RUNTIME := $(KERNELS) $(BYTECODE)

# the maneuver simulator's numba kernels, compiled once into numba's on-disk cache
# (vacts_design/maneuver/__pycache__), so that no `vacts simulate` or test compiles them
MANEUVER := $(VENV)/.maneuver-stamp
$(MANEUVER): $(STAMP) vacts_design/maneuver/compiled.py
	$(PY) -c "from vacts_design.maneuver.compiled import warmup; warmup()"
	@touch $(MANEUVER)
venv demo bench test: $(MANEUVER)

venv: $(RUNTIME)

demo: $(RUNTIME)
	@echo "== vacts point configs/vacts_table2.yaml"; $(VENV)/bin/vacts point configs/vacts_table2.yaml
	@for s in studies/*.yaml; do \
	  if grep -q '^optimize:' $$s; then echo "== vacts optimize $$s"; $(VENV)/bin/vacts optimize $$s --jobs 2 -q || exit 1; \
	  elif grep -q '^maneuver:' $$s; then echo "== vacts simulate $$s"; $(VENV)/bin/vacts simulate $$s -q || exit 1; \
	  else echo "== vacts run $$s"; $(VENV)/bin/vacts run $$s --jobs 2 -q || exit 1; fi; done
	@echo; echo "Reports (open in a browser):"; ls -1 $(CURDIR)/results/*/report.html

bench: $(RUNTIME)
	$(PY) benchmarks/run.py $(BENCH_ARGS)

test: $(RUNTIME)
	$(PY) -m ruff check .
	$(PY) -m ruff format --check .
	$(VENV)/bin/lint-imports
	$(PY) -m mypy
	$(PY) -m pytest -q

lint: $(STAMP)
	$(PY) -m ruff check .
	$(VENV)/bin/lint-imports
	$(PY) -m mypy

format: $(STAMP)
	$(PY) -m ruff format .
	$(PY) -m ruff check --fix .

clean:
	rm -rf $(VENV) build *.egg-info vacts_design/kernels/_aot_*
