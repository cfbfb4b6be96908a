# The render pipeline: one target per stage output under $(OUT), each depending on its
# program, its input files and a parameter stamp that is rewritten only when that stage's
# parameters change, so a changed parameter reruns only what depends on it.
#
#   make render [SCENE=scenes/x.gltf] [OUT=out/x] [METHOD=] [WIDTH=] [HEIGHT=] [SPP=] [VPLS=] [CLUSTERS=]
#               [SLICE=] [ALPHA=] [BETA=] [OMEGA=] [SEED=] [THREADS=] [EXPOSURE=] [PIPE=1] [VIS_FLAGS=] [SHADE_FLAGS=]
#               [CROP="X Y W H"] [VPL_FLAGS=]
#
# METHOD=reference: every VPL with full visibility (radiance from vpls.vpl and receivers.rcv directly).
# METHOD=full: lightcuts with full visibility: slice, cluster, complete-vis --method full, shade.
# METHOD=bamc: the same with visibility completed by Boolean Adaptive Matrix Completion.
# METHOD=amc or gauss: the same with the paper's baselines (real-valued AMC, boolean Gauss-Jordan).
# VIS_FLAGS, SHADE_FLAGS, VPL_FLAGS: further options of complete-vis, shade and vplgen (e.g.
# --sampling uniform, --vsl, --min-depth 1).
# PIPE=1: complete-vis | shade through a pipe (the two overlap; vis.vis is then not kept).
# CROP="X Y W H": only that window of the WIDTH x HEIGHT image (receivergen --crop); the EXR keeps
# the window's place in the image (its data window), so it can be compared with a whole reference.

SHELL := /bin/bash
SCENE ?= scenes/cornell-box.gltf
NAME := $(basename $(notdir $(SCENE)))
OUT ?= out/$(NAME)
BIN ?= build/bin
WIDTH ?= 200
HEIGHT ?= 150
SPP ?= 4
VPLS ?= 100000
SEED ?= 1
METHOD ?= bamc
CLUSTERS ?= 1000
SLICE ?= 1000
ALPHA ?= 0.025
BETA ?= 0.025
OMEGA ?= 0.4
VIS_FLAGS ?=
SHADE_FLAGS ?=
VPL_FLAGS ?=
THREADS ?=
EXPOSURE ?= 0
PIPE ?=
CROP ?=

ifeq ($(wildcard $(SCENE)),)
$(error SCENE=$(SCENE): no such file)
endif
ifeq ($(filter $(METHOD),reference full bamc amc gauss),)
$(error METHOD=$(METHOD) is not available; use METHOD=bamc, full, amc, gauss or reference)
endif
# The sources the shade program's OpenCL kernel is built from (compiled into it at run time).
KERNELS := $(wildcard kernels/*.cl kernels/*.h)

threads := $(if $(THREADS),--threads $(THREADS))
# Only the rates the method reads (complete-vis warns of the others): full none, amc and gauss alpha.
vis_options := --method $(METHOD) $(if $(filter full,$(METHOD)),,--alpha $(ALPHA)) $(if $(filter bamc,$(METHOD)),--beta $(BETA) --omega $(OMEGA)) --seed $(SEED) $(VIS_FLAGS)
.DELETE_ON_ERROR:
.PHONY: render FORCE

render: $(OUT)/image.exr $(OUT)/image.png
	@echo "render: $(OUT)/image.png"

# $(call stamp,NAME,PARAMETERS): $(OUT)/.NAME.params holds the stage's parameters and changes
# only when they do.
define stamp
$(OUT)/.$(1).params: FORCE
	@mkdir -p $(OUT); printf '%s\n' '$(2)' | cmp -s - $$@ || printf '%s\n' '$(2)' > $$@
endef
$(eval $(call stamp,vplgen,$(SCENE) $(VPLS) $(SEED) $(VPL_FLAGS)))
$(eval $(call stamp,receivergen,$(SCENE) $(WIDTH) $(HEIGHT) $(SPP) $(SEED) $(CROP)))
$(eval $(call stamp,reference,$(SCENE)))
$(eval $(call stamp,slice,$(SLICE)))
$(eval $(call stamp,cluster,$(CLUSTERS) $(SEED)))
$(eval $(call stamp,complete-vis,$(SCENE) $(METHOD) $(ALPHA) $(BETA) $(OMEGA) $(SEED) $(VIS_FLAGS)))
$(eval $(call stamp,shade,$(METHOD) $(SHADE_FLAGS)))
$(eval $(call stamp,combine,$(EXPOSURE)))

# $(call timed,STAGE,COMMAND): runs COMMAND and keeps its wall time in $(OUT)/.STAGE.seconds.
timed = t0=$$(date +%s.%N); $(2) && awk "BEGIN { printf \"%.3f\n\", $$(date +%s.%N) - $$t0 }" > $(OUT)/.$(1).seconds

$(OUT)/vpls.vpl: $(BIN)/vplgen $(SCENE) $(OUT)/.vplgen.params
	$(call timed,vplgen,$(BIN)/vplgen $(SCENE) -o $@ --count $(VPLS) --seed $(SEED) $(VPL_FLAGS) $(threads))

$(OUT)/receivers.rcv: $(BIN)/receivergen $(SCENE) $(OUT)/.receivergen.params
	$(call timed,receivergen,$(BIN)/receivergen $(SCENE) -o $@ --width $(WIDTH) --height $(HEIGHT) --spp $(SPP) --seed $(SEED) $(if $(strip $(CROP)),--crop $(CROP)) $(threads))

ifeq ($(METHOD),reference)
timed_stages := vplgen receivergen reference
$(OUT)/radiance.rad: $(BIN)/reference $(SCENE) $(OUT)/vpls.vpl $(OUT)/receivers.rcv $(OUT)/.reference.params
	$(call timed,reference,$(BIN)/reference $(SCENE) $(OUT)/vpls.vpl $(OUT)/receivers.rcv -o $@ $(threads))
else
timed_stages := vplgen receivergen slice cluster $(if $(filter 1,$(PIPE)),complete-vis+shade,complete-vis shade)
$(OUT)/slices.slc: $(BIN)/slice $(OUT)/receivers.rcv $(OUT)/.slice.params
	$(call timed,slice,$(BIN)/slice $(OUT)/receivers.rcv -o $@ --size $(SLICE))

$(OUT)/cuts.cut: $(BIN)/cluster $(OUT)/vpls.vpl $(OUT)/receivers.rcv $(OUT)/slices.slc $(OUT)/.cluster.params
	$(call timed,cluster,$(BIN)/cluster $(OUT)/vpls.vpl $(OUT)/receivers.rcv $(OUT)/slices.slc -o $@ --clusters $(CLUSTERS) --seed $(SEED) $(threads))

ifeq ($(PIPE),1)
$(OUT)/radiance.rad: $(BIN)/complete-vis $(BIN)/shade $(KERNELS) $(SCENE) $(OUT)/receivers.rcv $(OUT)/vpls.vpl $(OUT)/slices.slc $(OUT)/cuts.cut $(OUT)/.complete-vis.params $(OUT)/.shade.params
	$(call timed,complete-vis+shade,set -o pipefail; $(BIN)/complete-vis $(SCENE) $(OUT)/receivers.rcv $(OUT)/slices.slc $(OUT)/cuts.cut -o - $(vis_options) $(threads) | $(BIN)/shade $(OUT)/receivers.rcv $(OUT)/vpls.vpl $(OUT)/cuts.cut --vis - -o $@ $(SHADE_FLAGS) $(threads))
else
$(OUT)/vis.vis: $(BIN)/complete-vis $(SCENE) $(OUT)/receivers.rcv $(OUT)/slices.slc $(OUT)/cuts.cut $(OUT)/.complete-vis.params
	$(call timed,complete-vis,$(BIN)/complete-vis $(SCENE) $(OUT)/receivers.rcv $(OUT)/slices.slc $(OUT)/cuts.cut -o $@ $(vis_options) $(threads))

$(OUT)/radiance.rad: $(BIN)/shade $(KERNELS) $(OUT)/receivers.rcv $(OUT)/vpls.vpl $(OUT)/cuts.cut $(OUT)/vis.vis $(OUT)/.shade.params
	$(call timed,shade,$(BIN)/shade $(OUT)/receivers.rcv $(OUT)/vpls.vpl $(OUT)/cuts.cut --vis $(OUT)/vis.vis -o $@ $(SHADE_FLAGS) $(threads))
endif
endif

$(OUT)/timings.json: $(OUT)/radiance.rad
	@printf '{' > $@; sep=; for s in $(timed_stages); do \
	  if [ -f $(OUT)/.$$s.seconds ]; then printf '%s"seconds_%s": %s' "$$sep" $$s "$$(cat $(OUT)/.$$s.seconds)" >> $@; sep=', '; fi; done; \
	printf '}\n' >> $@

$(OUT)/image.exr $(OUT)/image.png &: $(BIN)/combine $(OUT)/receivers.rcv $(OUT)/radiance.rad $(OUT)/timings.json $(OUT)/.combine.params
	$(BIN)/combine $(OUT)/receivers.rcv $(OUT)/radiance.rad -o $@ --png $(OUT)/image.png --exposure $(EXPOSURE) --attributes $(OUT)/timings.json
