# Two commands a new user needs: `make demo` and `make test`. Both create .venv on first use.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
DEV    := $(VENV)/.installed-dev

.PHONY: demo test lint bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	# the CPU build of torch first: an unpinned torch would pull a CUDA build of several GB
	$(BIN)/python -m pip install --quiet --no-compile torch==2.13.0
	$(BIN)/python -m pip install --quiet --no-compile -e .
	# byte-compile on every core at once (pip does it file by file); a third-party file that
	# does not compile is left to import time, as pip leaves it: its status and warnings ignored
	$(BIN)/python -m compileall -q -j 0 $(VENV)/lib > /dev/null 2>&1 || true
	touch $(STAMP)

# the test and lint tools: `make test` and `make lint` only, so that `make demo` skips them
$(DEV): $(STAMP)
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $(DEV)

# every method at 900 veh/lane/h with the shipped policies, 5 simulated minutes after a 2 minute
# warm-up, seed 1: the table beside the paper's, then the paths of its plots
demo: $(STAMP)
	$(BIN)/harl-aim reproduce --pretrained --flows 900 --seeds 1 --hv-shares 0.8 \
	    --duration 300 --warmup 120 --no-progress --out results/demo

test: $(DEV)
	$(BIN)/lint-imports
	$(BIN)/python -m pytest -q

lint: $(DEV)
	$(BIN)/ruff check src tests bench scripts

bench: $(STAMP)
	$(BIN)/python bench/sim_speed.py

clean:
	rm -rf $(VENV) results/demo
