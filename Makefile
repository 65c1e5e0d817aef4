# ajar: the two commands of the README, and the others.
#   make demo   - install missing Debian packages, build (Release), run the main job on the bundled sample -> out/demo/
#   make test   - install missing Debian packages, build, run all tests through ctest
#   make bench  - Google Benchmark cases (medians, baselines in the same process)
#   make eval   - evaluations -> eval/report.md
#   make model  - the detector training recipe (models/train.sh, <= 100 min on 2 cores)
BUILD ?= build
JOBS ?= $(shell nproc 2>/dev/null || echo 2)
CMAKE_FLAGS ?=
LAUNCHER := $(shell command -v ccache >/dev/null 2>&1 && echo -DCMAKE_CXX_COMPILER_LAUNCHER=ccache -DCMAKE_C_COMPILER_LAUNCHER=ccache)

.PHONY: all deps configure build test demo bench eval model rescorer clean

all: build

deps:
	@scripts/install-deps

configure: deps
	@mkdir -p $(BUILD)
	@cmake -S . -B $(BUILD) -DCMAKE_BUILD_TYPE=Release $(LAUNCHER) $(CMAKE_FLAGS) > $(BUILD)/configure.log 2>&1 \
	  || (cat $(BUILD)/configure.log; exit 1)

build: configure
	cmake --build $(BUILD) -j $(JOBS)

test: build
	ctest --test-dir $(BUILD) --output-on-failure -j $(JOBS)

demo: build
	scripts/demo.sh $(BUILD)

bench: build
	$(BUILD)/bench/ajar_bench --benchmark_repetitions=5 --benchmark_report_aggregates_only=true

eval: build
	scripts/eval.sh $(BUILD)

model: build
	models/train.sh

# The optional second-stage handle re-scorer (models/handle_rescorer.onnx) on the detector that
# `make model` left in $AJAR_CACHE/train, with 600 of the renders `make model` made (candidates,
# training, val table, export + OpenCV check).
rescorer: build
	OMP_WAIT_POLICY=PASSIVE /usr/bin/python3 models/tools/train_rescorer.py all --arch det --size 64 \
	  --context 2 --epochs 8 --lr 2e-3 --alpha 0.1 --ajar $(BUILD)/cli/ajar \
	  --synth $${AJAR_CACHE:-$$HOME/.cache/ajar}/synth_train_7001_1200 --synth-frames 600

clean:
	rm -rf $(BUILD) out
