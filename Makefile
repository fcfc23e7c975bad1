PY ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

BENCH_VENV := .venv-bench
BENCH_STAMP := $(BENCH_VENV)/.installed

.PHONY: demo test bench clean

$(STAMP): pyproject.toml
	@command -v $(PY) >/dev/null 2>&1 || { echo "need $(PY) on PATH (or: make PY=python3)"; exit 2; }
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -e '.[test,peers,cluster]'
	@touch $(STAMP)

demo: $(STAMP)
	$(BIN)/motionfusion demo --out demo_out

test: $(STAMP)
	$(BIN)/python -m pytest -q

# aeon (the classification peers) pins older numba/numpy: it gets its own environment
$(BENCH_STAMP): pyproject.toml
	$(PY) -m venv $(BENCH_VENV)
	$(BENCH_VENV)/bin/pip install -q --upgrade pip
	$(BENCH_VENV)/bin/pip install -q -e '.[bench]'
	@touch $(BENCH_STAMP)

bench: $(STAMP) $(BENCH_STAMP)
	@for b in benchmarks/bench_*.py; do \
	  case $$b in *bench_classification.py) py=$(BENCH_VENV)/bin/python;; *) py=$(BIN)/python;; esac; \
	  echo "== $$b ($$py)"; $$py $$b || exit 1; done

clean:
	rm -rf $(VENV) $(BENCH_VENV) demo_out
