# make demo  : set everything up and run the main job
# make test  : set everything up and run every test
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
BUILD := build
APT_PACKAGES := cmake libsundials-dev python3-venv curl xz-utils locales gcc-aarch64-linux-gnu gcc-mingw-w64-x86-64 \
  qemu-user wine wine64 valgrind openssl

.PHONY: all deps venv cross build fmus demo docs-images arm-pictures recordings test test-c test-py asan-build test-asan \
  fuzz soak test-sundials7 sundials7 lint bench bench-against clean test-fresh

all: build

# System packages: installed with apt-get when running as root, otherwise named.
deps:
	@missing=""; \
	command -v cmake >/dev/null 2>&1 || missing="$$missing cmake"; \
	command -v curl >/dev/null 2>&1 || missing="$$missing curl"; \
	command -v xz >/dev/null 2>&1 || missing="$$missing xz-utils"; \
	[ -f /usr/include/cvode/cvode.h ] || missing="$$missing libsundials-dev"; \
	$(PYTHON) -c 'import ensurepip' >/dev/null 2>&1 || missing="$$missing python3-venv"; \
	[ -f /usr/share/i18n/locales/de_DE ] || missing="$$missing locales"; \
	command -v aarch64-linux-gnu-gcc >/dev/null 2>&1 || missing="$$missing gcc-aarch64-linux-gnu"; \
	command -v x86_64-w64-mingw32-gcc >/dev/null 2>&1 || missing="$$missing gcc-mingw-w64-x86-64"; \
	command -v qemu-aarch64 >/dev/null 2>&1 || missing="$$missing qemu-user"; \
	command -v wine >/dev/null 2>&1 || missing="$$missing wine wine64"; \
	command -v valgrind >/dev/null 2>&1 || missing="$$missing valgrind"; \
	command -v openssl >/dev/null 2>&1 || missing="$$missing openssl"; \
	if [ -n "$$missing" ]; then \
	  if [ "$$(id -u)" = 0 ]; then \
	    echo "installing:$$missing"; \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $$missing >/dev/null; \
	  else \
	    echo "missing system packages:$$missing"; \
	    echo "install them with: sudo apt-get install -y$$missing"; exit 1; \
	  fi; \
	fi
	@# a decimal-comma host locale for the locale tests (tests/test_locale.py skips without it)
	@if ! locale -a 2>/dev/null | grep -qix 'de_DE\.utf-\?8'; then \
	  if [ "$$(id -u)" = 0 ]; then localedef -i de_DE -f UTF-8 de_DE.UTF-8 || echo "note: localedef failed: the locale tests will skip"; \
	  else echo "note: the locale tests skip without de_DE.UTF-8: sudo localedef -i de_DE -f UTF-8 de_DE.UTF-8"; fi; \
	fi

$(VENV)/.installed: pyproject.toml | deps
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[test]'
	touch $@

venv: $(VENV)/.installed

FMI_HEADERS = $$($(PY) -c 'import fmpy, os; print(os.path.join(os.path.dirname(fmpy.__file__), "c-code"))')

# SUNDIALS CVODE: the system's where it can serve (>= 6, and 7.x without MPI), else 7.1.1 built from its
# pinned source (tools/sundials.sh says which, and why, in one line). SUNDIALS_PREFIX=<prefix> offers another.
SUNDIALS := tools/sundials.sh
PINNED_SUNDIALS := $(CURDIR)/build-sundials/host/install
CHOOSE_SUNDIALS = set -e; prefix=$$($(SUNDIALS) choose $(SUNDIALS_PREFIX)); \
	if [ "$$prefix" = "$(PINNED_SUNDIALS)" ]; then $(SUNDIALS) build host; fi
# The FMU binaries of the cross targets (fmu_src/cmake/<toolchain>.cmake), each against the pinned
# SUNDIALS built for it: build-cross/<platform>/manip_fmi{2,3}.{so,dll} and its fmu_master.
CROSS := aarch64-linux:aarch64-linux-gnu x86_64-windows:x86_64-w64-mingw32
cross: venv
	@set -e; for t in $(CROSS); do p=$${t%%:*}; tc=$${t##*:}; \
	  $(SUNDIALS) build $$p; \
	  cmake -S fmu_src -B build-cross/$$p -DCMAKE_TOOLCHAIN_FILE=$(CURDIR)/fmu_src/cmake/$$tc.cmake \
	    -DCMAKE_BUILD_TYPE=Release -DMANIP_FMU_ONLY=ON -DFMI_HEADERS_DIR="$(FMI_HEADERS)" \
	    -DSUNDIALS_ROOT=$(CURDIR)/build-sundials/$$p/install >/dev/null; \
	  cmake --build build-cross/$$p -j 2 >/dev/null; echo "built build-cross/$$p"; done

build: venv cross
	@$(CHOOSE_SUNDIALS); \
	cmake -S fmu_src -B $(BUILD) -U 'SUNDIALS_*' -DCMAKE_BUILD_TYPE=Release -DFMI_HEADERS_DIR="$(FMI_HEADERS)" \
	  -DMANIP_PYTHON="$(CURDIR)/$(PY)" -DSUNDIALS_ROOT="$$prefix" >/dev/null
	cmake --build $(BUILD) -j 2

# The presets as FMUs, FMI 2.0 and 3.0, in build/fmus/ (CMake's fmus target, part of the build)
fmus: build

demo: fmus
	$(PY) -m harness.demo

# The arm as every log's URDF draws it, in headless Chromium (three.js + urdf-loader from npm):
# runs/arm-rr.png, runs/arm-panda.png. Not part of `make test`: it needs a browser.
arm-pictures: demo
	@command -v chromium >/dev/null || { [ "$$(id -u)" = 0 ] && apt-get install -y -qq chromium npm >/dev/null; } || \
	  { echo "install chromium and npm: sudo apt-get install -y chromium npm"; exit 1; }
	cd tools/urdf-viewer && npm install --no-package-lock --no-audit --no-fund --silent
	$(PY) -m harness.cli simulate panda --stop-time 2 --input ct --out runs/arm-panda.mcap --quiet
	$(PY) tools/urdf-viewer/shoot.py runs/demo.mcap runs/arm-rr.png
	$(PY) tools/urdf-viewer/shoot.py runs/arm-panda.mcap runs/arm-panda.png

# The README's picture: the demo's plot as SVG (text, reproducible)
docs-images: demo
	$(PY) -c "from harness.plot import plot_run; plot_run('runs/demo.mcap', 'docs/images/demo.svg')"

test-c: build
	ctest --test-dir $(BUILD) --output-on-failure

test-py: venv build
	$(PY) -m pytest -q

# The C tests and every pytest test again over a core and FMU built with AddressSanitizer and UBSan.
ASAN_BUILD := build-asan
ASAN_ENV = MANIP_CORE_LIB=$(CURDIR)/$(ASAN_BUILD)/libmanipcore.so \
	LD_PRELOAD="$$(gcc -print-file-name=libasan.so) $$(gcc -print-file-name=libubsan.so)" \
	ASAN_OPTIONS=detect_leaks=0:halt_on_error=1 UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1
asan-build: venv
	@$(CHOOSE_SUNDIALS) 2>/dev/null; cmake -S fmu_src -B $(ASAN_BUILD) -U 'SUNDIALS_*' -DCMAKE_BUILD_TYPE=Debug \
	  -DMANIP_SANITIZE=ON -DFMI_HEADERS_DIR="$(FMI_HEADERS)" -DSUNDIALS_ROOT="$$prefix" >/dev/null
	cmake --build $(ASAN_BUILD) -j 2

test-asan: asan-build
	ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1 \
	ctest --test-dir $(ASAN_BUILD) --output-on-failure
	$(ASAN_ENV) $(PY) -m pytest -q -p no:cacheprovider

# FMI call sequences fuzzed over the ASan/UBSan build, long: FUZZ_CALLS per FMU, for a revolute and a
# prismatic arm in FMI 2 and 3 (tests/fmi_fuzz.py; `make test` runs 100,000 calls, twice).
FUZZ_CALLS ?= 500000
FUZZ_SEED ?= 1
fuzz: asan-build
	@mkdir -p $(ASAN_BUILD)/fuzz; for r in rr rp; do for v in 2 3; do \
	  $(ASAN_ENV) $(PY) -m harness.cli build $$r \
	    -o $(ASAN_BUILD)/fuzz/$$r-fmi$$v.fmu --fmi $$v --platform x86_64-linux >/dev/null || exit 1; done; done
	$(ASAN_ENV) $(PY) -m tests.fmi_fuzz $(ASAN_BUILD)/fuzz/*.fmu --calls $(FUZZ_CALLS) --seed $(FUZZ_SEED)

# SUNDIALS 7 (the FMU builds with 6.x and 7.x): the pinned 7.1.1 (tools/sundials.sh), CVODE alone, static and
# position-independent, without MPI, installed in build-sundials/host/install.
sundials7: | deps
	$(SUNDIALS) build host

# The core and FMUs built against SUNDIALS 7, and the C tests and the Python tests that integrate with CVODE
# again over them (the core's own algorithms and the harness do not depend on SUNDIALS).
S7_BUILD := build-s7
S7_TESTS := tests/test_fmu_reference.py tests/test_fmu_semantics.py tests/test_fmu_states.py \
  tests/test_fmu_stick_slip.py tests/test_joint_limits.py tests/test_fmi_fuzz.py tests/test_long_runs.py \
  tests/test_cosim_engines.py tests/test_sundials_choice.py tests/test_model_exchange.py tests/test_harness.py \
  tests/test_lecture_rr.py tests/test_lecture_rp.py tests/test_presets.py tests/test_bad_input.py
test-sundials7: venv sundials7
	set -o pipefail; cmake -S fmu_src -B $(S7_BUILD) -U 'SUNDIALS_*' -DCMAKE_BUILD_TYPE=Release -DFMI_HEADERS_DIR="$(FMI_HEADERS)" \
	  -DSUNDIALS_ROOT=$(PINNED_SUNDIALS) | grep "SUNDIALS"
	cmake --build $(S7_BUILD) -j 2
	ctest --test-dir $(S7_BUILD) --output-on-failure
	MANIP_CORE_LIB=$(CURDIR)/$(S7_BUILD)/libmanipcore.so $(PY) -m pytest -q -p no:cacheprovider $(S7_TESTS)

# The long runs (tests/soak.py): 10,000 FMU cycles in the C master with flat memory, valgrind over
# 1,000, and a 5,000-run batch on two workers (`make test` runs short versions).
soak: build
	$(PY) -m tests.soak

# The README's two commands on fresh Debian 12 and 13 roots (debootstrap; root; not part of `make test`).
test-fresh:
	tools/test-fresh.sh

lint: venv
	$(PY) -m ruff check harness tests bench tools

test: test-c lint test-py test-asan test-sundials7

# The benchmark compiles Pinocchio header-only against Debian's Eigen.
bench: venv build
	$(PY) bench/fmu_sim.py
	$(PY) bench/logging_overhead.py
	$(PY) bench/batch.py
	@[ -d /usr/include/eigen3 ] || { [ "$$(id -u)" = 0 ] && apt-get install -y -qq libeigen3-dev >/dev/null; } || \
	  echo "note: apt-get install libeigen3-dev to time Pinocchio from C++"
	$(PY) bench/kernels.py
	$(PY) bench/sundials_kernels.py
	$(PY) bench/identify.py
	$(PY) bench/ssp_system.py
	$(PY) bench/model_exchange.py

# This checkout's FMU against an earlier revision's (REV, default the one #14's targets were stated at)
bench-against: venv build
	$(PY) bench/fmu_against.py --instructions $(if $(REV),--rev $(REV))

# The sample logs in recordings/ (each under 2 MB)
recordings: build
	$(PY) -m harness.recordings

clean:
	rm -rf $(BUILD) $(ASAN_BUILD) $(S7_BUILD) build-cross build-sundials build-fresh build-bench $(VENV)
