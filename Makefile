# make              environment (if needed) + build/mouse, build/mouse-paper, build/mouse-pybullet
# make test         the test suite (what .ci/run calls)
# make figures      the README's simulation figures, regenerated from the built models
# make render-deps  Debian's Mesa EGL, for MuJoCo's offscreen rendering (root; apt-get)
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
SRC    := $(shell find mbuild -name '*.py' -o -name '*.json') sources/manifest.yaml $(wildcard sources/tables/*.yaml)

.PHONY: all venv test bench analysis clean figures render-deps
all: build/mouse/mouse.urdf build/mouse-paper/mouse-paper.urdf build/mouse-pybullet/mouse-pybullet.urdf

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

build/mouse-pybullet/mouse-pybullet.urdf: $(STAMP) recipes/mouse-pybullet.yaml recipes/mouse.yaml $(SRC)
	$(BIN)/mbuild build recipes/mouse-pybullet.yaml --out build/mouse-pybullet
	@touch $@

# MuJoCo renders offscreen through EGL (MUJOCO_GL=egl); Mesa's software EGL needs no GPU
RENDER_PKGS := libegl1 libgl1-mesa-dri libgles2
render-deps:
	@dpkg -s $(RENDER_PKGS) >/dev/null 2>&1 || { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $(RENDER_PKGS) >/dev/null; }

figures: all render-deps
	$(BIN)/python examples/simulation_figures.py

test: $(STAMP) render-deps
	$(BIN)/python -m pytest -n 2 -q

bench: $(STAMP)
	$(BIN)/python benchmarks/build_time.py
	$(BIN)/python benchmarks/moment_arms.py
	$(BIN)/python benchmarks/simulate.py

analysis: build/mouse/analysis/moment_arms/moment_arms.csv
build/mouse/analysis/moment_arms/moment_arms.csv: build/mouse/mouse.urdf
	$(BIN)/mbuild analyse moment-arms recipes/mouse.yaml

clean:
	rm -rf build
