# make        environment (if needed) + build/mouse and build/mouse-paper
# make test   the test suite (what .ci/run calls)
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
SRC    := $(shell find mbuild -name '*.py' -o -name '*.json') sources/manifest.yaml $(wildcard sources/tables/*.yaml)

.PHONY: all venv test bench analysis clean
all: build/mouse/mouse.urdf build/mouse-paper/mouse-paper.urdf

venv: $(STAMP)
$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $@

build/mouse/mouse.urdf: $(STAMP) recipes/mouse.yaml $(SRC)
	$(BIN)/mbuild build recipes/mouse.yaml --out build/mouse
	@touch $@

build/mouse-paper/mouse-paper.urdf: $(STAMP) recipes/mouse-paper.yaml recipes/mouse.yaml $(SRC)
	$(BIN)/mbuild build recipes/mouse-paper.yaml --out build/mouse-paper
	@touch $@

test: $(STAMP)
	$(BIN)/python -m pytest -n 2 -q

bench: $(STAMP)
	$(BIN)/python benchmarks/build_time.py
	$(BIN)/python benchmarks/moment_arms.py

analysis: build/mouse/analysis/moment_arms/moment_arms.csv
build/mouse/analysis/moment_arms/moment_arms.csv: build/mouse/mouse.urdf
	$(BIN)/mbuild analyse moment-arms recipes/mouse.yaml

clean:
	rm -rf build
