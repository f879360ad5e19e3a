# `make demo` and `make test` each do the whole setup on a fresh Debian machine.
SHELL := /bin/bash
VENV ?= .venv
PY := $(VENV)/bin/python
PIP := $(VENV)/bin/pip
APT_PACKAGES := libllvm19 assimp-testmodels assimp-utils ffmpeg chromium xvfb libgl1-mesa-dri libglx-mesa0
SETUP_STAMP := $(VENV)/.setup-stamp
APT_STAMP := .cache/apt-stamp
DEMO_OUT ?= runs/demo

.PHONY: setup apt demo test test-slow bench clean

apt: $(APT_STAMP)
$(APT_STAMP):
	@missing=$$(for p in $(APT_PACKAGES); do dpkg -s $$p >/dev/null 2>&1 || echo $$p; done); \
	if [ -n "$$missing" ]; then \
	  echo "installing apt packages: $$missing"; \
	  SUDO=$$( [ "$$(id -u)" = 0 ] || echo sudo ); \
	  $$SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq $$missing; \
	fi
	@mkdir -p .cache && touch $@

setup: apt $(SETUP_STAMP)
$(SETUP_STAMP): pyproject.toml Makefile
	test -x $(PY) || python3 -m venv $(VENV)
	$(PIP) install -q --upgrade pip
	$(PIP) install -q torch==2.13.0
	$(PIP) install -q -e '.[dev,diffusion,meshlab,ray,usd,fbx]'
	touch $@

demo: setup
	$(PY) -m mi_pipeline.cli demo --out $(DEMO_OUT)

test: setup
	$(PY) -m pytest -q

test-slow: setup
	$(PY) -m pytest -q -m slow

# bench/test_split.py needs a dataset (--data DIR); the rest run on shipped scenes.
BENCHES := gbuffers pathtime denoise reproject bake predict flicker dataset refine
bench: setup
	for b in $(BENCHES); do $(PY) bench/$$b.py || exit 1; done

clean:
	rm -rf $(VENV) .cache runs
