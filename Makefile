# insproc: two set-up commands do everything on a fresh machine with Python 3.11 and pip.
#   make run    create .venv if missing, install, process the shipped sample into out/
#   make test   install the test extras if needed, run the whole suite
#   make bench  speed and memory benchmarks -> benchmarks/results.json

PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
PIP    := $(BIN)/python -m pip
STAMP_RUN  := $(VENV)/.installed-run
STAMP_TEST := $(VENV)/.installed-test
OUT    ?= out
JOBS   ?= 2

.PHONY: run test bench lint clean help

help:
	@echo "make run | make test | make bench | make lint | make clean"

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(PIP) install --quiet --upgrade pip

$(STAMP_RUN): pyproject.toml | $(BIN)/python
	$(PIP) install --quiet -e .
	@touch $@

$(STAMP_TEST): pyproject.toml $(STAMP_RUN)
	$(PIP) install --quiet -e '.[test]'
	@touch $@

run: $(STAMP_RUN)
	$(BIN)/insproc run configs/examples/drive-0708-sample.yaml -o $(OUT) --overwrite

test: $(STAMP_TEST)
	OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 $(BIN)/python -m pytest -n $(JOBS) -q

bench: $(STAMP_TEST)
	OPENBLAS_NUM_THREADS=1 $(BIN)/python benchmarks/run.py

# real car drive (../shared/data/drive-0708): GNSS outages vs RTK fixes -> benchmarks/real_drive.json
.PHONY: real-drive
real-drive: $(STAMP_RUN)
	OPENBLAS_NUM_THREADS=1 $(BIN)/python benchmarks/real_drive.py

lint: $(STAMP_TEST)
	$(PIP) install --quiet ruff
	$(BIN)/ruff check --select F insproc tests benchmarks

clean:
	rm -rf $(OUT) .pytest_cache .hypothesis benchmarks/data

# SIGINT, SIGTERM, SIGKILL at 20 random moments of `insproc run` and `insproc batch`, the
# output invariants checked after each (not part of `make test`) -> benchmarks/kill_test.json
.PHONY: kill-test
kill-test: $(STAMP_TEST)
	OPENBLAS_NUM_THREADS=1 $(BIN)/python benchmarks/kill_test.py
