# Two entry points for a fresh machine: `make atlas` (the default synthetic run) and `make test`.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
CORES  ?= 2
# The CPU wheel of torch; GPU users: `make install TORCH_SPEC="torch==<your build>"` or pre-install torch in the venv.
TORCH_SPEC ?= torch==2.13.0

.PHONY: install atlas prepare test test-fast bench report clean

$(BIN)/ndm: pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet "$(TORCH_SPEC)"
	$(BIN)/python -m pip install --quiet -e ".[test]"
	touch $(BIN)/ndm

install: $(BIN)/ndm

atlas: install
	$(BIN)/snakemake --cores $(CORES) atlas

prepare: install
	$(BIN)/snakemake --cores $(CORES) prepare

report: install
	$(BIN)/snakemake --cores $(CORES) atlas --report results/report.html

test: install
	PATH="$(abspath $(BIN)):$$PATH" $(BIN)/python -m pytest -q

# The unit suite on $(CORES) pytest-xdist workers (about 2.5 min on 2 vCPUs, 4.2 min on one worker).
test-fast: install
	PATH="$(abspath $(BIN)):$$PATH" $(BIN)/python -m pytest -q -m "not slow" -n $(CORES)

bench: install
	PATH="$(abspath $(BIN)):$$PATH" $(BIN)/python bench/run.py

clean:
	rm -rf results .snakemake
