# make              environment (if needed) + build/mouse, build/mouse-paper, build/mouse-pybullet, and
#                   build/mouse/report/index.html by the quick path (about 2 min; no root: the renders
#                   are skipped, the page says so, without Mesa's EGL; Fig. 9 at one Sobol N)
# make test         the test suite (what .ci/run calls)
# make figures      the simulation figures of docs/simulation.md, regenerated from the built models
# make render-deps  Debian's Mesa EGL, for MuJoCo's offscreen rendering (root; apt-get)
# make report-deps  Debian's Chromium, the headless browser the report's test opens it in (root; apt-get)
# make analysis     every analysis of build/mouse, the renders and build/mouse/report/index.html, Fig. 9
#                   converged (minutes more)
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
SRC    := $(shell find mbuild -name '*.py' -o -name '*.json') sources/manifest.yaml $(wildcard sources/tables/*.yaml)

.PHONY: all venv test bench analysis clean figures render-deps report-deps report-figures pybullet-512 readme
all: build/mouse/mouse.urdf build/mouse-paper/mouse-paper.urdf build/mouse-pybullet/mouse-pybullet.urdf \
     build/mouse/report/index.html

venv: $(STAMP)
$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $@

build/mouse/mouse.urdf: $(STAMP) recipes/mouse.yaml $(SRC)
	$(BIN)/mbuild build recipes/mouse.yaml --out build/mouse
	@touch $@

# the report page by `analyse all --quick` (Fig. 9 at one Sobol N; the renders only where MuJoCo can
# render offscreen); `make analysis` redoes it in full
build/mouse/report/index.html: build/mouse/mouse.urdf
	$(BIN)/mbuild analyse all recipes/mouse.yaml --build build/mouse --quick

build/mouse-paper/mouse-paper.urdf: $(STAMP) recipes/mouse-paper.yaml recipes/mouse.yaml $(SRC)
	$(BIN)/mbuild build recipes/mouse-paper.yaml --out build/mouse-paper
	@touch $@

build/mouse-pybullet/mouse-pybullet.urdf: $(STAMP) recipes/mouse-pybullet.yaml recipes/mouse.yaml $(SRC)
	$(BIN)/mbuild build recipes/mouse-pybullet.yaml --out build/mouse-pybullet
	@touch $@

# MuJoCo renders offscreen through EGL (MUJOCO_GL=egl); Mesa's software EGL needs no GPU
RENDER_PKGS := libegl1 libegl-mesa0 libgl1-mesa-dri libgles2
render-deps:
	@dpkg -s $(RENDER_PKGS) >/dev/null 2>&1 || { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $(RENDER_PKGS) >/dev/null; }

# tests/test_report_html.py opens build/<name>/report/index.html in headless Chromium
REPORT_PKGS := chromium
report-deps:
	@dpkg -s $(REPORT_PKGS) >/dev/null 2>&1 || { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $(REPORT_PKGS) >/dev/null; }

# Optional: pybullet 3.2.7 from its source distribution with its compile-time link limit raised from
# 128 to 512, replacing the stock wheel in .venv, for users who need all 223 DoFs of build/mouse in
# pybullet (about 8 min on 2 cores). To go back to the stock wheel, which the tests are written for:
# .venv/bin/python -m pip install --force-reinstall --no-deps pybullet==3.2.7
PYBULLET_SRC := build/pybullet-src
pybullet-512: $(STAMP)
	rm -rf $(PYBULLET_SRC) && mkdir -p $(PYBULLET_SRC)
	$(BIN)/python -m pip download --quiet --no-deps --no-binary :all: pybullet==3.2.7 -d $(PYBULLET_SRC)
	tar xzf $(PYBULLET_SRC)/pybullet-3.2.7.tar.gz -C $(PYBULLET_SRC)
	sed -i 's/^#define MAX_DEGREE_OF_FREEDOM 128$$/#define MAX_DEGREE_OF_FREEDOM 512/' \
	  $(PYBULLET_SRC)/pybullet-3.2.7/examples/SharedMemory/SharedMemoryCommands.h
	grep -q '^#define MAX_DEGREE_OF_FREEDOM 512$$' $(PYBULLET_SRC)/pybullet-3.2.7/examples/SharedMemory/SharedMemoryCommands.h
	$(BIN)/python -m pip install --quiet --force-reinstall --no-deps $(PYBULLET_SRC)/pybullet-3.2.7

figures: all render-deps
	$(BIN)/python examples/simulation_figures.py

# no root needed: without Mesa's EGL or Chromium their tests skip, saying so; CI (CI=true) installs
# both first, and there a missing one fails its tests
test: $(STAMP) $(if $(filter true,$(CI)),render-deps report-deps)
	$(BIN)/python -m pytest -n 2 -q

bench: $(STAMP)
	$(BIN)/python benchmarks/build_time.py
	$(BIN)/python benchmarks/moment_arms.py
	$(BIN)/python benchmarks/simulate.py
	$(BIN)/python benchmarks/analyse.py

# phony: the analyses depend on the code as much as on the model, so every run redoes them (minutes)
analysis: build/mouse/mouse.urdf render-deps
	$(BIN)/mbuild analyse all recipes/mouse.yaml --build build/mouse

# the README's pictures of the model and Fig. 7, from build/mouse (after `make analysis`)
report-figures: analysis
	$(BIN)/python examples/report_figures.py

# the README's "At a glance" block, from what these runs write into build/readme/ (minutes; the benchmark
# measures dm_control's rodent only where dm_control is installed: `pip install -e '.[bench]'`)
readme: all
	mkdir -p build/readme
	$(BIN)/mbuild build recipes/mouse-locomotion.yaml --out build/mouse-locomotion
	$(BIN)/mbuild analyse claims recipes/mouse.yaml --build build/mouse
	$(BIN)/mbuild simulate build/mouse --controller stand --seconds 5 --json build/readme/stand.json \
	  --trajectory build/readme/stand.npz
	$(BIN)/mbuild track build/mouse mocap/mouse_mocap_frames_0000-1799.h5 --out build/readme/track --no-pictures
	$(BIN)/python benchmarks/simulate.py --json build/readme/bench.json --table docs/simulation.md --table README.md
	$(BIN)/python examples/readme_glance.py --build build/mouse --stand build/readme/stand.json \
	  --track build/readme/track --bench build/readme/bench.json

clean:
	rm -rf build
