# The two commands of the README: `make demo` and `make test`. Both set up .venv first.
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: setup test lint demo clean

setup: $(STAMP)

# torch first and pinned: `pip install torch==2.13.0` takes the local CPU wheel; anything looser
# would pull a multi-GB CUDA build.
$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet torch==2.13.0
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $@

lint: setup
	$(BIN)/ruff check .

test: setup lint
	$(BIN)/pytest

# Every service as a local process, two instructions over HTTP, phases and outcomes printed.
demo: setup
	$(BIN)/bivla demo --checkpoint checkpoints/bi-vla-default

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache
