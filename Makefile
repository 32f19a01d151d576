# iwp-codegen: `make generate` and `make test` set up everything they need on a fresh Debian
# machine (apt-get for the C toolchain and Eigen, a local .venv from pyproject.toml).
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
CONFIG ?= configs/paper.toml
# The committed generated/ is the kit of configs/paper.toml; any other config goes, unless OUT is
# given, to build/generated-<config name>/ (its libraries to <OUT>/build/), never over generated/.
CONFIG_NAME := $(basename $(notdir $(CONFIG)))
ifeq ($(abspath $(CONFIG)),$(abspath configs/paper.toml))
OUT ?= generated
else
OUT ?= build/generated-$(CONFIG_NAME)
endif
# generated/'s libraries go to build/ (where the binding and the tests look); another kit's to its own build/
# the kit's own warnings are errors here (its tests); a consumer's build of a kit keeps them warnings
KIT_STRICT := IWP_WERROR=-Werror
ifeq ($(abspath $(OUT)),$(abspath generated))
KIT_BUILD := BUILD=$(CURDIR)/build $(KIT_STRICT)
RESULTS ?= results
else
KIT_BUILD := $(KIT_STRICT)
RESULTS ?= build/results-$(CONFIG_NAME)
endif
# make generate CONTROLLERS=pid: only those (comma-separated); ALLOW_UNSTABLE=1: generate despite a
# violated stability condition (the affected files and generated/manifest.json say so).
CONTROLLERS ?=
ALLOW_UNSTABLE ?=
GENERATE_FLAGS := $(if $(CONTROLLERS),--controllers $(CONTROLLERS)) \
                  $(if $(filter 1 yes true,$(ALLOW_UNSTABLE)),--allow-unstable)
# the firmware checks of `make test` and `make firmware`: Cortex-M toolchain and newlib, QEMU,
# cppcheck (MISRA addon), MPFR (the portable math's reference)
FIRMWARE_APT_PACKAGES := gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm cppcheck libmpfr-dev
# Frama-C (Eva, WP): `make prove` and the f32 reachable proofs of `make test` (c_runtime/prove); Why3
# and Z3: the provers of WP's contract mode
PROVE_APT_PACKAGES := frama-c-base why3 z3
# clang and its libFuzzer/sanitizer runtime (libclang-rt-14-dev): the fuzz targets of c_runtime/fuzz
APT_PACKAGES := build-essential libeigen3-dev cmake clang libclang-rt-14-dev $(FIRMWARE_APT_PACKAGES) \
                $(PROVE_APT_PACKAGES)
FUZZ_SECONDS ?= 600
FUZZ_CONFIG ?=
FUZZ_TARGETS ?=
FUZZ_CONFIG_FILE := $(if $(filter %.toml,$(FUZZ_CONFIG)),$(FUZZ_CONFIG),configs/$(FUZZ_CONFIG).toml)
FUZZ_KIT := build/generated-$(basename $(notdir $(FUZZ_CONFIG_FILE)))
# the C build of a kit compiles in parallel
JOBS ?= $(shell nproc 2>/dev/null || echo 1)
# make bench counts instructions with callgrind
BENCH_APT_PACKAGES := valgrind

.PHONY: setup system-deps generate golden build run-examples test bench report stability experiment plant-studies sweep identify-demo \
        coulomb-study fuzz firmware build-matrix mathcheck misra prove bench-day docs clean

system-deps:
	@missing=""; \
	for p in $(APT_PACKAGES); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	$(PYTHON) -c "import venv, ensurepip" 2>/dev/null || missing="$$missing python3-venv"; \
	if [ -n "$$missing" ]; then \
	  echo "make: installing Debian packages:$$missing"; \
	  sudo=""; [ "$$(id -u)" -eq 0 ] || sudo=sudo; \
	  $$sudo apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$sudo apt-get install -y -qq --no-install-recommends $$missing; \
	fi

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[test]'
	touch $@

setup: system-deps $(STAMP)

generate: setup
	$(PY) -m app.cli generate --config $(CONFIG) --out $(OUT) $(GENERATE_FLAGS)
	$(MAKE) -j$(JOBS) -C $(OUT) $(KIT_BUILD) all $(if $(CONTROLLERS),,sim)

# Update the golden files (generated/, committed) from the current sources: test_golden's --update.
golden: setup
	$(PY) -m pytest -q tests/test_golden.py::test_regeneration_matches_committed_generated_folder --update-golden
	$(MAKE) -j$(JOBS) -C generated BUILD=$(CURDIR)/build $(KIT_STRICT) all sim
	for kit in $(wildcard generated-*); do $(MAKE) -j$(JOBS) -C $$kit BUILD=$(CURDIR)/build/golden/$$kit $(KIT_STRICT) all || exit 1; done

build: setup
	$(MAKE) -j$(JOBS) -C $(OUT) $(KIT_BUILD) all $(if $(CONTROLLERS),,sim)

# The kit's example mains (one per controller and precision), each printing its e1 RMS and faults.
run-examples: generate
	$(MAKE) -s -C $(OUT) $(KIT_BUILD) run-examples

report: setup
	$(PY) -m app.cli report --out generated/derivation_report.md

stability: setup
	$(PY) -m app.cli stability --config $(CONFIG)

# Every committed model-plant kit's experiment-like study (simulation/plant_study.py): generated-<name>/
# (built into build/golden/ as make golden does) into results/<name>/ (e1 RMS table, error figure).
plant-studies: setup
	for kit in $(wildcard generated-*); do $(PY) -m simulation.plant_study --config $$kit/config.toml --kit $$kit \
	  --build build/golden/$$kit --out results/$${kit#generated-} || exit 1; done

# The paper's experiment (section 6) on the generated C: results/ (committed) is its output.
experiment: generate
	$(PY) -m app.cli experiment --config $(CONFIG) --kit $(OUT) --out $(RESULTS) $(if $(filter 1 yes true,$(ALLOW_UNSTABLE)),--allow-unstable)

# The worked robustness study (README, issue 11): results/sweep/ (committed) is its output; a fresh
# run each time (an interrupted `iwp sweep` resumes, but not across a rebuilt library).
sweep: generate
	rm -rf results/sweep
	$(PY) -m app.cli sweep --config configs/sweeps/robustness.toml --runs 1000 --out results/sweep

test: setup
	$(PY) -m pytest -q

# libFuzzer + ASan + UBSan on every generated controller, FUZZ_SECONDS each (c_runtime/fuzz/):
# generated/ by default; FUZZ_CONFIG=projection (a name in configs/ or a .toml path) generates
# that config's kit into build/generated-<name>/ first and fuzzes it (FUZZ_TARGETS: a subset).
ifeq ($(FUZZ_CONFIG),)
fuzz: generate
	$(PY) c_runtime/fuzz/fuzz.py run --seconds $(FUZZ_SECONDS) $(FUZZ_TARGETS)
else
fuzz: setup
	$(PY) -m app.cli generate --config $(FUZZ_CONFIG_FILE) --out $(FUZZ_KIT) --quiet $(GENERATE_FLAGS)
	$(PY) c_runtime/fuzz/fuzz.py run --generated $(FUZZ_KIT) --seconds $(FUZZ_SECONDS) $(FUZZ_TARGETS)
endif

# Frama-C Eva on every controller and precision of generated/, reachable states and arbitrary
# parameters, and WP on the step's contract (c_runtime/prove/), two analyses at a time; an
# analysis whose inputs are unchanged since build/prove is not run again (PROVE_FLAGS=--fresh
# runs all): results/proof.md (docs/proof.md)
PROVE_FLAGS ?=
prove: setup
	nice $(PY) c_runtime/prove/prove.py --out results/proof.md $(PROVE_FLAGS)

# Speed ratios measured side by side in one run (never asserted in tests), after the pipeline's own
# timings (generate cold and warm, the C build); BENCH_TEST=1 also times make test.
bench: generate
	@dpkg -s $(BENCH_APT_PACKAGES) >/dev/null 2>&1 || { sudo=""; [ "$$(id -u)" -eq 0 ] || sudo=sudo; \
	  $$sudo apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$sudo apt-get install -y -qq $(BENCH_APT_PACKAGES); }
	$(PY) tests/bench_speed.py --pipeline $(if $(filter 1 yes true,$(BENCH_TEST)),--with-test)

# 24 hours (8.64e7 periods) of every f32 controller's loop of the rig profile (configs/rig.toml, its
# kit in build/generated-rig) through _step_counts, on paper-fit and on paper-fit with Coulomb
# friction (0.002, 0.1) V: e1 RMS of the first minute, the hours and the last minute, written into
# docs/c-api.md (a bench: half an hour of CPU in 8 processes, not in make test; BENCH_HOURS=4: a shorter run).
RIG_PROFILE := configs/rig.toml
BENCH_HOURS ?= 24
bench-day: setup
	$(PY) -m app.cli generate --config $(RIG_PROFILE) --out build/generated-rig --quiet
	nice $(PY) tests/bench_day.py --kit build/generated-rig --config $(RIG_PROFILE) --coulomb 0,0 \
	  --coulomb 0.002,0.1 --jobs 8 --hours $(BENCH_HOURS) --doc docs/c-api.md

# Every controller built for Cortex-M4F (f32) / Cortex-M7 (f64) at -O2 and -Os: sizes, worst-case
# stack, undefined symbols, instructions per step on QEMU, the processor-in-the-loop comparison.
firmware: build
	$(PY) c_runtime/firmware/firmware.py --out results/firmware.md

# The whole build matrix (issue 19: gcc and clang over -std x -O with -march=native, every unsafe
# float flag, the M4 under QEMU), printed; make test runs a sample, make firmware writes it all.
build-matrix: build
	nice $(PY) c_runtime/firmware/build_matrix.py

# The portable math against a correctly rounded reference: every float of each f32 range, 10^7
# random doubles per f64 function (MPFR); a few minutes of one core.
mathcheck: setup
	nice $(PY) c_runtime/firmware/mathcheck.py --out results/portable_math.md

# MISRA C:2012 (cppcheck's addon) on the generated controllers (f32, f64) and the portable math, with the documented deviations.
misra: generate
	$(PY) c_runtime/firmware/misra.py --report results/misra.md

# The tables of docs/ that the code prints (docs/kit.md: the example mains' e1 RMS); tests check them.
docs: build
	$(PY) tests/kit_table.py --doc docs/kit.md

clean:
	rm -rf .cache build .pytest_cache

# The identification workflow on a simulated rig (issue 14): excite with the config's prior plant,
# record on RIG's plant (the "unknown" rig), identify, write results/identification/; then a copy
# of the config naming the identified set (rig.toml): its stability table and its generated C.
RIG ?= configs/heavy-wheel.toml
IDENT_BUILD := build/identification
IDENT_OUT := results/identification
# the date written into the demo's entry and report: fixed, so a rerun on an unchanged tree leaves
# results/identification/ as committed (the date is provenance, not a result)
IDENT_DATE ?= 2026-12-14
identify-demo: generate
	$(PY) -m app.cli excite --config $(CONFIG) --out $(IDENT_BUILD)
	$(PY) -m app.cli record --config $(RIG) --excitation $(IDENT_BUILD)/excitation.csv --out $(IDENT_BUILD)/log.csv
	$(PY) -m app.cli identify --log $(IDENT_BUILD)/log.csv --config $(CONFIG) --name identified \
	  --date $(IDENT_DATE) --out $(IDENT_OUT)/plant.toml
	cp $(IDENT_BUILD)/excitation.md $(IDENT_OUT)/excitation.md
	sed 's/^set = .*/set = "identified"\nplants_file = "plant.toml"/' $(CONFIG) > $(IDENT_OUT)/rig.toml
	$(PY) -m app.cli stability --config $(IDENT_OUT)/rig.toml
	$(PY) -m app.cli generate --config $(IDENT_OUT)/rig.toml --out $(IDENT_BUILD)/generated

# The Coulomb study of docs/identification.md (issue 21): identify with and without the Coulomb
# terms on logs of the independent simulator (tests/reference/rig.py); results/coulomb/.
coulomb-study: build
	nice $(PY) tests/coulomb_study.py --out results/coulomb --doc docs/identification.md
