# Many-lights renderer with Boolean Adaptive Matrix Completion of visibility.
#
#   make render    install missing Debian packages, build, render scenes/cornell-box.gltf
#   make test      the same set-up, then every test; ends with "N passed, N failed"
#   make           build every program into build/bin/
#   make SANITIZE=address,undefined test   the same tests on a sanitizer build (build-san/)
#   make clean     remove build outputs

SHELL := /bin/bash
.DEFAULT_GOAL := all
VERSION := 0.1.0

SANITIZE ?=
ifeq ($(SANITIZE),)
BUILD ?= build
else
BUILD ?= build-san
endif
BIN := $(BUILD)/bin
OBJ := $(BUILD)/obj

CXX ?= g++
OPT ?= -O2
CXXFLAGS ?=
CXXFLAGS += -std=c++17 $(OPT) -g -Wall -Wextra -MMD -MP -pthread -DAMC_VERSION='"$(VERSION)"' \
            -I. -I/usr/include/stb -I/usr/include/eigen3 -I/usr/include/OpenEXR -I/usr/include/Imath
LDFLAGS ?=
# Each program links only the libraries it uses: OpenImageIO (hundreds of libraries, 0.3 s at
# start) is the unit tests' alone, which write test images with it.
LDFLAGS += -Wl,--as-needed
LDLIBS := -ltinygltf -lstb -lembree3 -lOpenImageIO -lOpenImageIO_Util -lOpenEXR-3_1 -lIex-3_1 -lImath-3_1 -ltbb -lxxhash -lOpenCL -lpthread
FUZZ ?=
ifneq ($(FUZZ),)
CXXFLAGS += -fsanitize=fuzzer-no-link,address -fno-omit-frame-pointer
LDFLAGS += -fsanitize=address
endif
ifneq ($(SANITIZE),)
CXXFLAGS += -fsanitize=$(SANITIZE) -fno-omit-frame-pointer -fno-sanitize-recover=all
LDFLAGS += -fsanitize=$(SANITIZE)
endif

# Debian packages the build, the tests and the benchmarks need.
DEB_PACKAGES := g++ make pkgconf libembree-dev libopenexr-dev libopenimageio-dev openimageio-tools libglm-dev \
  libtinygltf-dev nlohmann-json3-dev libstb-dev opencl-headers ocl-icd-opencl-dev pocl-opencl-icd clinfo \
  libtbb-dev libcli11-dev libxxhash-dev libeigen3-dev libgtest-dev gnuplot-nox python3 clang-14 libclang-rt-14-dev

# ---------------------------------------------------------------------------------------------
# Sources

FORMAT_SRC := $(wildcard formats/*.cpp)
LIB_SRC := $(wildcard stages/lib/*.cpp)
STAGES := $(patsubst stages/%/main.cpp,%,$(wildcard stages/*/main.cpp))
# Each stage's algorithm sits beside its main.cpp as a library the tests link too.
STAGE_LIB_SRC := $(filter-out %/main.cpp,$(foreach s,$(STAGES),$(wildcard stages/$(s)/*.cpp)))
UNIT_SRC := $(wildcard tests/unit/*.cpp)

obj = $(patsubst %.cpp,$(OBJ)/%.o,$(1))
CORE_OBJ := $(call obj,$(FORMAT_SRC) $(LIB_SRC))
STAGE_LIB_OBJ := $(call obj,$(STAGE_LIB_SRC))
PROGRAMS := $(addprefix $(BIN)/,$(STAGES))

FUZZ_SRC := $(wildcard tests/fuzz/*.cpp)
FUZZ_PROGRAMS := $(patsubst tests/fuzz/%.cpp,$(BIN)/%,$(FUZZ_SRC))
FUZZ_SECONDS ?= 60
BENCH_SRC := $(wildcard tests/bench/*.cpp)
BENCH_PROGRAMS := $(patsubst tests/bench/%.cpp,$(BIN)/%,$(BENCH_SRC))

.PHONY: all deps test unit-tests render clean help fuzz fuzz-targets bench bench-cluster bench-vis bench-shade bench-sweep bench-paper
.DELETE_ON_ERROR:

all: $(PROGRAMS) $(BIN)/unit_tests $(BUILD)/lib/count_threads.so

$(OBJ)/%.o: %.cpp
	@mkdir -p $(@D)
	$(CXX) $(CXXFLAGS) -c $< -o $@

# The OpenCL kernel with the shared headers inlined, as a C++ string literal for stages/shade.
KERNEL_PARTS := kernels/types.h kernels/bsdf.h kernels/estimator.h kernels/lanes.h kernels/shade.cl
$(BUILD)/gen/shade_cl.inc: $(KERNEL_PARTS)
	@mkdir -p $(@D)
	{ echo 'R"AMCCL('; sed '/^#include "/d' $(KERNEL_PARTS); echo ')AMCCL"'; } > $@
$(OBJ)/stages/shade/opencl.o: $(BUILD)/gen/shade_cl.inc
$(OBJ)/stages/shade/opencl.o: CXXFLAGS += -I$(BUILD)/gen
# complete-vis's ray loops (sqrt without errno; no contraction keeps the floats those of
# Scene::shadowRay).
$(OBJ)/stages/complete-vis/complete_vis.o: CXXFLAGS += -O3 -fno-math-errno -ffp-contract=off
# bamc's full-column bookkeeping (bytes to bits, the basis rows) vectorizes at -O3.
$(OBJ)/stages/complete-vis/bamc.o: CXXFLAGS += -O3
$(OBJ)/stages/complete-vis/shaft.o: CXXFLAGS += -O3
# The shadow-ray packets and the estimator in lanes vectorize the same way (no contraction: the
# floats of Scene::shadowRay and of the scalar estimator); the estimator's selects need
# operations that may be computed where their result is not used (-fno-trapping-math: no value
# changes).
$(OBJ)/stages/lib/shadow_packet.o $(OBJ)/stages/lib/estimator_lanes.o: CXXFLAGS += -O3 -fno-math-errno -ffp-contract=off
$(OBJ)/stages/lib/estimator_lanes.o: CXXFLAGS += -fno-trapping-math

$(BUILD)/libamc.a: $(CORE_OBJ) $(STAGE_LIB_OBJ)
	@mkdir -p $(@D)
	rm -f $@ && ar rcs $@ $^

# One rule per stage: its main.cpp plus the project library.
define stage_rule
$(BIN)/$(1): $(call obj,stages/$(1)/main.cpp) $(BUILD)/libamc.a
	@mkdir -p $$(@D)
	$$(CXX) $$(LDFLAGS) $$^ -o $$@ $$(LDLIBS)
endef
$(foreach s,$(STAGES),$(eval $(call stage_rule,$(s))))

$(BIN)/unit_tests: $(call obj,$(UNIT_SRC)) $(BUILD)/libamc.a
	@mkdir -p $(@D)
	$(CXX) $(LDFLAGS) $^ -o $@ $(LDLIBS) -lgtest -lgtest_main

# The CLI tests' preload library that counts the threads a program starts (no sanitizer: it is
# loaded before the program's own libraries).
$(BUILD)/lib/count_threads.so: tests/cli/count_threads.c
	@mkdir -p $(@D)
	cc -std=c11 -O2 -Wall -Wextra -shared -fPIC $< -o $@ -ldl -pthread

$(BIN)/fuzz_%: $(OBJ)/tests/fuzz/fuzz_%.o $(BUILD)/libamc.a
	@mkdir -p $(@D)
	$(CXX) $(LDFLAGS) -fsanitize=fuzzer $^ -o $@ $(LDLIBS)

fuzz-targets: $(FUZZ_PROGRAMS)

$(BIN)/bench_%: $(OBJ)/tests/bench/bench_%.o $(BUILD)/libamc.a
	@mkdir -p $(@D)
	$(CXX) $(LDFLAGS) $^ -o $@ $(LDLIBS)

-include $(shell find $(OBJ) -name '*.d' 2>/dev/null)

# ---------------------------------------------------------------------------------------------
# Set-up: install whatever Debian package is missing (as root, or through sudo).

deps:
	@missing=$$(for p in $(DEB_PACKAGES); do \
	    dpkg-query -W -f='$${Status}\n' $$p 2>/dev/null | grep -q '^install ok installed$$' || echo $$p; done); \
	if [ -z "$$missing" ]; then echo "deps: all Debian packages present"; exit 0; fi; \
	echo "deps: installing" $$missing; \
	if [ "$$(id -u)" = 0 ]; then SUDO=; elif command -v sudo >/dev/null; then SUDO=sudo; \
	else echo "deps: error: not root and no sudo; install as root: apt-get install" $$missing >&2; exit 1; fi; \
	$$SUDO env DEBIAN_FRONTEND=noninteractive apt-get update -q >/dev/null && \
	$$SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -q $$missing >/dev/null && \
	echo "deps: installed" $$missing

# ---------------------------------------------------------------------------------------------
# Tests: GoogleTest units plus CLI tests of the programs; tests/run prints "N passed, N failed".

test: deps
	$(MAKE) --no-print-directory all
	tests/run $(BUILD)

# ---------------------------------------------------------------------------------------------

render: deps
	$(MAKE) --no-print-directory all
	$(MAKE) --no-print-directory -f pipelines/render.mk render BIN=$(BIN)

# ---------------------------------------------------------------------------------------------
# Benchmarks (not part of make test): results go to bench/.

# libFuzzer targets for every reader and the glTF loader (clang 14), FUZZ_SECONDS each.
fuzz: deps
	$(MAKE) --no-print-directory all
	$(MAKE) --no-print-directory BUILD=build-fuzz CXX=clang++-14 FUZZ=1 fuzz-targets
	tests/fuzz/run build-fuzz $(FUZZ_SECONDS)

bench-cluster: deps
	$(MAKE) --no-print-directory $(BIN)/bench_cluster
	@mkdir -p bench
	$(BIN)/bench_cluster bench/cluster.md

bench-vis: deps
	$(MAKE) --no-print-directory all $(BIN)/bench_bamc
	pipelines/bench-vis $(BIN)

bench-shade: deps
	$(MAKE) --no-print-directory all
	pipelines/bench-shade $(BIN)

# pipelines/sweep on the Cornell box and modern-hall against the reference: bench/results.md, plots.
bench-sweep: deps
	$(MAKE) --no-print-directory all
	pipelines/bench-sweep $(BIN)

# The paper's Cornell box configuration (800x600x4, 100k VPLs, 1000 clusters) against the
# brute-force reference: bench/paper.md.
bench-paper: deps
	$(MAKE) --no-print-directory all
	pipelines/bench-paper $(BIN)

bench: bench-cluster bench-vis bench-shade bench-sweep bench-paper

clean:
	rm -rf build build-san build-fuzz

help:
	@sed -n '3,9p' Makefile
