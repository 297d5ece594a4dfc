# The README's two commands: `make demo` (main job) and `make test`. Both set up what is missing.
BUILD ?= build
JOBS ?= 2
CMAKE_FLAGS ?= -DCMAKE_BUILD_TYPE=Release

.PHONY: all setup build test ctest pytest demo bench bench-latency bench-record bench-twohost clean

all: build

setup:
	@bash tools/setup.sh

build: setup
	@[ -f $(BUILD)/build.ninja ] || cmake -S . -B $(BUILD) -G Ninja $(CMAKE_FLAGS)
	@cmake --build $(BUILD) -j$(JOBS)

ctest: build
	cd $(BUILD) && ctest --output-on-failure -j$(JOBS)

pytest: build
	.venv/bin/python -m pytest -q tests

test: build
	@cd $(BUILD) && ctest --output-on-failure -j$(JOBS); c=$$?; cd ..; \
	 .venv/bin/python -m pytest -q tests; p=$$?; \
	 echo "ctest exit $$c, pytest exit $$p"; [ $$c -eq 0 ] && { [ $$p -eq 0 ] || [ $$p -eq 5 ]; }

demo: build
	@.venv/bin/python -m reflex_tools.demo

# Every bench-* with its defaults; bench-bridge also writes its per-sample latencies and their CDF.
BENCH_BRIDGE_OUT = $(BUILD)/bench/bench-bridge
bench: build
	@rm -f $(BENCH_BRIDGE_OUT)/latencies.csv
	@for b in $(BUILD)/bin/bench-*; do echo "== $$b"; \
	  case $$b in */bench-bridge) tools/netns-run $$b --out $(BENCH_BRIDGE_OUT);; *) tools/netns-run $$b;; esac; done
	@if [ -f $(BENCH_BRIDGE_OUT)/latencies.csv ]; then \
	  .venv/bin/python -m reflex_tools.latency_cdf $(BENCH_BRIDGE_OUT)/latencies.csv --out $(BENCH_BRIDGE_OUT)/latency_cdf.png; \
	 else echo "bench-bridge wrote no latencies ($(BENCH_BRIDGE_OUT)/latencies.csv): no CDF figure"; fi

# Pipeline latency over udpm in an isolated namespace, realtime mode (>= 60 s).
bench-latency: build
	@.venv/bin/python -m reflex_tools.bench_latency

# Recording completeness over udpm, realtime: 2 x 60 s, recorded vs expected per channel.
bench-record: build
	@.venv/bin/python -m reflex_tools.bench_record --seconds 60 --runs 2
# Pipeline latency across two simulated hosts (bridge | the rest, veth link, ?ttl=1), alternating
# with one-host runs (docs/security.md, "Two hosts").
bench-twohost: build
	@.venv/bin/python -m reflex_tools.bench_latency --hosts both

clean:
	rm -rf $(BUILD)
