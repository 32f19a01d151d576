# iwp-codegen: `make generate` and `make test` set up everything they need on a fresh Debian
# machine (apt-get for the C toolchain and Eigen, a local .venv from pyproject.toml).
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
CONFIG ?= configs/paper.toml
# make generate CONTROLLERS=pid: only those (comma-separated); ALLOW_UNSTABLE=1: generate despite a
# violated stability condition (the affected files and generated/manifest.json say so).
CONTROLLERS ?=
ALLOW_UNSTABLE ?=
GENERATE_FLAGS := $(if $(CONTROLLERS),--controllers $(CONTROLLERS)) \
                  $(if $(filter 1 yes true,$(ALLOW_UNSTABLE)),--allow-unstable)
# clang and its libFuzzer/sanitizer runtime (libclang-rt-14-dev): the fuzz targets of c_runtime/fuzz
APT_PACKAGES := build-essential libeigen3-dev clang libclang-rt-14-dev
FUZZ_SECONDS ?= 600
# the C build of generated/ compiles in parallel
JOBS ?= $(shell nproc 2>/dev/null || echo 1)

.PHONY: setup system-deps generate golden build test bench report stability experiment fuzz clean

system-deps:
	@missing=""; \
	for p in $(APT_PACKAGES); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	$(PYTHON) -c "import venv, ensurepip" 2>/dev/null || missing="$$missing python3-venv"; \
	if [ -n "$$missing" ]; then \
	  echo "make: installing Debian packages:$$missing"; \
	  sudo=""; [ "$$(id -u)" -eq 0 ] || sudo=sudo; \
	  $$sudo apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$sudo apt-get install -y -qq $$missing; \
	fi

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[test]'
	touch $@

setup: system-deps $(STAMP)

generate: setup
	$(PY) -m codegen.cli generate --config $(CONFIG) --out generated $(GENERATE_FLAGS)
	$(MAKE) -j$(JOBS) -C generated BUILD=$(CURDIR)/build

# Update the golden files (generated/, committed) from the current sources: test_golden's --update.
golden: setup
	$(PY) -m pytest -q tests/test_golden.py::test_regeneration_matches_committed_generated_folder --update-golden
	$(MAKE) -C generated BUILD=$(CURDIR)/build

build: setup
	$(MAKE) -j$(JOBS) -C generated BUILD=$(CURDIR)/build

report: setup
	$(PY) -m codegen.cli report --out generated/derivation_report.md

stability: setup
	$(PY) -m codegen.cli stability --config $(CONFIG)

# The paper's experiment (section 6) on the generated C: results/ (committed) is its output.
experiment: generate
	$(PY) -m codegen.cli experiment --config $(CONFIG) --out results $(if $(filter 1 yes true,$(ALLOW_UNSTABLE)),--allow-unstable)

test: setup
	$(PY) -m pytest -q

# libFuzzer + ASan + UBSan on every generated controller, FUZZ_SECONDS each (c_runtime/fuzz/).
fuzz: generate
	$(PY) c_runtime/fuzz/fuzz.py run --seconds $(FUZZ_SECONDS)

# Speed ratios measured side by side in one run (never asserted in tests), after the pipeline's own
# timings (generate cold and warm, the C build); BENCH_TEST=1 also times make test.
bench: generate
	$(PY) tests/bench_speed.py --pipeline $(if $(filter 1 yes true,$(BENCH_TEST)),--with-test)

clean:
	rm -rf .cache build .pytest_cache
