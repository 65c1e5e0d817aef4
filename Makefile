# ajar: the two commands of the README, and the others.
#   make demo   - install missing Debian packages, build (Release), run the main job on the bundled sample -> out/demo/
#   make test   - install missing Debian packages, build, run all tests through ctest
#   make bench  - Google Benchmark cases (medians, baselines in the same process)
#   make eval   - evaluations -> eval/report.md
#   make model  - the detector training recipe (models/train.sh, <= 100 min on 2 cores)
#   make test-sanitize - the whole ctest suite built with ASan + UBSan (own folder build-sanitize/)
#   make fuzz   - libFuzzer harnesses for every reader (clang, build-fuzz/), FUZZ_SECONDS each
BUILD ?= build
JOBS ?= $(shell nproc 2>/dev/null || echo 2)
CMAKE_FLAGS ?=
LAUNCHER := $(shell command -v ccache >/dev/null 2>&1 && echo -DCMAKE_CXX_COMPILER_LAUNCHER=ccache -DCMAKE_C_COMPILER_LAUNCHER=ccache)

.PHONY: all deps configure build test test-sanitize fuzz demo bench eval model rescorer clean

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

# ASan + UBSan: own build folder, no benchmarks; leaks are checked (tests/sanitizer/lsan.supp holds
# the suppressions: none needed so far). CTEST_ARGS picks a part, e.g. CTEST_ARGS="-R badinput".
SAN_BUILD ?= build-sanitize
test-sanitize: deps
	@mkdir -p $(SAN_BUILD)
	@cmake -S . -B $(SAN_BUILD) -DCMAKE_BUILD_TYPE=RelWithDebInfo -DAJAR_SANITIZE=ON -DAJAR_BUILD_BENCH=OFF \
	  -DAJAR_WITH_VISP=OFF $(LAUNCHER) $(CMAKE_FLAGS) > $(SAN_BUILD)/configure.log 2>&1 || (cat $(SAN_BUILD)/configure.log; exit 1)
	cmake --build $(SAN_BUILD) -j $(JOBS)
	ASAN_OPTIONS=detect_leaks=1:strict_string_checks=1:detect_stack_use_after_return=1:check_initialization_order=1 \
	LSAN_OPTIONS=suppressions=$(CURDIR)/tests/sanitizer/lsan.supp:print_suppressions=0 \
	UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
	  ctest --test-dir $(SAN_BUILD) --output-on-failure -j $(JOBS) $(CTEST_ARGS)

# libFuzzer: clang 14, the readers' libraries with coverage + ASan + UBSan, one harness per reader,
# each run FUZZ_SECONDS on a copy of its seed corpus (fuzz/corpus/<name>, made from the bundled
# samples); a crash leaves its input in $(FUZZ_BUILD)/crashes/ and fails the target.
FUZZ_BUILD ?= build-fuzz
FUZZ_SECONDS ?= 60
fuzz:
	@AJAR_FUZZ=1 scripts/install-deps
	@mkdir -p $(FUZZ_BUILD)
	@CC=clang CXX=clang++ cmake -S . -B $(FUZZ_BUILD) -DCMAKE_BUILD_TYPE=RelWithDebInfo -DAJAR_BUILD_FUZZ=ON \
	  -DAJAR_BUILD_TESTS=OFF -DAJAR_BUILD_TOOLS=OFF -DAJAR_BUILD_BENCH=OFF -DAJAR_WITH_VISP=OFF -DBUILD_SHARED_LIBS=OFF \
	  $(LAUNCHER) $(CMAKE_FLAGS) \
	  > $(FUZZ_BUILD)/configure.log 2>&1 || (cat $(FUZZ_BUILD)/configure.log; exit 1)
	cmake --build $(FUZZ_BUILD) -j $(JOBS) --target ajar_fuzzers
	fuzz/run.sh $(FUZZ_BUILD) $(FUZZ_SECONDS)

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
