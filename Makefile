# traad — thin front door over CMake + Ninja.
#
#   make demo            deps, Release build, run the ring_waves example from the repo root (-> out/),
#                        then the committed trained ring policy against IDM only (spread, fuel)
#   make test            deps + SUMO 1.15, Release (-O2, assertions on; the test programs -Og) build
#                        of everything, ctest (the SUMO agreement included)
#   make test-sanitize   deps, Debug -O1 build with ASan + UBSan, ctest
#   make test-sumo       deps + SUMO 1.15, Release build, the SUMO agreement tests (ctest -L sumo)
#   make validation      as test-sumo, then regenerate docs/validation.md and its figure
#   make test-mpi        deps (OpenMPI included), Release build, the MPI tests (ctest -L mpi: traad-sweep
#                        and data-parallel PPO/TRPO under mpirun -n 2; docs/mpi.md)
#   make reproduce-rl    deps, Release build, the phase-1 sweeps of docs/reproduction.md at FLOW's
#                        budget (PPO/TRPO vs DiffPPO/DiffTRPO, 10 seeds: the ring -> out/rl_ring/,
#                        the figure-eight -> out/rl_figure_eight/), JOBS at a time, figures and tables
#   make reproduce-rl-deltas  the δ sweeps at FLOW's budget (DiffPPO/DiffTRPO at three δ each,
#                        10 seeds: the ring -> out/rl_ring/, the figure-eight -> out/rl_figure_eight/)
#   make reproduce-rl-paper  the phase-1 sweep at the paper's budget with its δ sweep (the figure-eight,
#                        10 seeds, and the ring, 3 seeds -> out/rl/)
#   make reproduce-distill  deps, Release build, phase 2 of docs/distillation.md from the sweeps'
#                        teachers in RING_DIR and F8_DIR (or RL_DIR): table, ablation, speed figures
#   make evaluate        deps, Release build of traad-evaluate, each examples/policies/<name>.policy.txt
#                        with its <name>.args flags on held-out seeds -> out/evaluation/<name>.json
#   make bench           deps (+ python3-torch), Release -march=native build of bench/, then
#                        bench/run.sh <build dir>: JSON in bench/results/, docs/benchmarks.md and
#                        docs/img/ regenerated (BENCH_QUICK=1 make bench for a short run)
#   make clean           remove the build trees
#
# Re-running any target is idempotent and incremental. Override on the command line, e.g.
#   make test BUILD=build/other JOBS=4 CMAKE_ARGS='-DTRAAD_WITH_CVODES=OFF'

BUILD          ?= build/release
SANITIZE_BUILD ?= build/sanitize
BENCH_BUILD    ?= build/bench
GENERATOR      ?= Ninja
JOBS           ?= 2
CMAKE          ?= cmake
CTEST          ?= ctest
# Release flags for demo and test: -O2 without -DNDEBUG, so assert() and eigen_assert stay on.
RELEASE_FLAGS  ?= -O2
SANITIZE_FLAGS ?= -g -O1
CMAKE_ARGS     ?=
CTEST_ARGS     ?=
DEMO           ?= ring_waves
DEMO_ARGS      ?=
# After the demo: the committed PPO policy on three held-out ring episodes, and the command that trained it.
DEMO_POLICY    ?= ring_ppo
DEMO_POLICY_TRAIN ?= figure_eight_rl --env ring --reward desired_eq --gate 0 --algo ppo --preset flow --log-std -1 --steps 2400000 --eval-every 4 --seed 1
# Where reproduce-distill finds the phase-1 sweeps (reproduce-rl's out/rl, out/rl_ring, out/rl_figure_eight).
RL_DIR         ?= out/rl
RING_DIR       ?= out/rl_ring
F8_DIR         ?= out/rl_figure_eight

.DEFAULT_GOAL := help
.PHONY: help deps configure build demo test reproduce-rl reproduce-rl-deltas reproduce-rl-paper reproduce-distill evaluate configure-sanitize test-sanitize test-sumo test-mpi validation configure-bench bench clean

help:
	@sed -n '3,27p' $(firstword $(MAKEFILE_LIST)) | sed 's/^# \{0,1\}//'

deps:
	./scripts/install-deps.sh

configure: deps
	$(CMAKE) -S . -B $(BUILD) -G $(GENERATOR) \
	  -DCMAKE_BUILD_TYPE=Release -DCMAKE_CXX_FLAGS_RELEASE="$(RELEASE_FLAGS)" $(CMAKE_ARGS)

build: configure
	$(CMAKE) --build $(BUILD) -j $(JOBS)

demo: configure
	$(CMAKE) --build $(BUILD) -j $(JOBS) --target $(DEMO) traad-evaluate
	mkdir -p out
	$(abspath $(BUILD))/examples/$(DEMO) $(DEMO_ARGS)
	@if [ -f examples/plot_$(DEMO).py ]; then /usr/bin/python3 examples/plot_$(DEMO).py; fi
	@echo "A trained vehicle damping the wave: $(DEMO_POLICY) (trained by: $(DEMO_POLICY_TRAIN))"
	$(abspath $(BUILD))/tools/traad-evaluate --policy examples/policies/$(DEMO_POLICY).policy.txt \
	  $$(cat examples/policies/$(DEMO_POLICY).args) --name $(DEMO_POLICY) --episodes 3 | /usr/bin/python3 examples/show_evaluation.py

test: build
	./scripts/install-deps.sh --sumo
	$(CTEST) --test-dir $(BUILD) --output-on-failure -j $(JOBS) $(CTEST_ARGS)

reproduce-rl: configure
	$(CMAKE) --build $(BUILD) -j $(JOBS) --target figure_eight_rl
	/usr/bin/python3 examples/ring_gradients.py run --bin $(abspath $(BUILD))/examples/figure_eight_rl --jobs $(JOBS) --out $(RING_DIR)
	/usr/bin/python3 examples/ring_gradients.py run --env figure_eight --bin $(abspath $(BUILD))/examples/figure_eight_rl \
	  --jobs $(JOBS) --out $(F8_DIR)

reproduce-rl-deltas: configure
	$(CMAKE) --build $(BUILD) -j $(JOBS) --target figure_eight_rl
	/usr/bin/python3 examples/ring_gradients.py run --delta-sweep --bin $(abspath $(BUILD))/examples/figure_eight_rl --jobs $(JOBS) \
	  --out $(RING_DIR)
	/usr/bin/python3 examples/ring_gradients.py run --env figure_eight --delta-sweep --bin $(abspath $(BUILD))/examples/figure_eight_rl \
	  --jobs $(JOBS) --out $(F8_DIR)

reproduce-rl-paper: configure
	$(CMAKE) --build $(BUILD) -j $(JOBS) --target figure_eight_rl
	/usr/bin/python3 examples/figure_eight_rl.py run --bin $(abspath $(BUILD))/examples/figure_eight_rl --jobs $(JOBS) --out $(RL_DIR)

reproduce-distill: configure
	$(CMAKE) --build $(BUILD) -j $(JOBS) --target traffic_aware_distill figure_eight_rl
	/usr/bin/python3 examples/traffic_aware_distill.py --bin $(abspath $(BUILD))/examples/traffic_aware_distill --rl-dir $(RL_DIR) --ring-dir $(RING_DIR) --f8-dir $(F8_DIR) \
	  --rl-bin $(abspath $(BUILD))/examples/figure_eight_rl --jobs $(JOBS)

# One JSON per committed policy (examples/policies/README.md); the default seed of traad-evaluate
# is far from every training run's.
evaluate: configure
	$(CMAKE) --build $(BUILD) -j $(JOBS) --target traad-evaluate
	@found=0; for policy in examples/policies/*.policy.txt; do \
	  [ -e "$$policy" ] || continue; found=1; \
	  name=$$(basename "$$policy" .policy.txt); args=examples/policies/$$name.args; \
	  [ -f "$$args" ] || { echo "make evaluate: $$args is missing (one line of traad-evaluate flags)" >&2; exit 1; }; \
	  echo "traad-evaluate $$name: $$(cat "$$args")"; \
	  $(abspath $(BUILD))/tools/traad-evaluate --policy "$$policy" $$(cat "$$args") \
	    --name "$$name" --json out/evaluation/$$name.json > /dev/null || exit 1; \
	  echo "  -> out/evaluation/$$name.json"; \
	done; \
	if [ $$found = 0 ]; then echo "make evaluate: no policy in examples/policies/ (nothing to evaluate)"; fi

test-sumo: build
	./scripts/install-deps.sh --sumo
	$(CTEST) --test-dir $(BUILD) --output-on-failure -L sumo $(CTEST_ARGS)

test-mpi: build
	$(CTEST) --test-dir $(BUILD) --output-on-failure -L mpi $(CTEST_ARGS)

validation: test-sumo
	/usr/bin/python3 tests/sumo/validation_report.py --traad-sim $(abspath $(BUILD))/tools/traad-sim

configure-sanitize: deps
	$(CMAKE) -S . -B $(SANITIZE_BUILD) -G $(GENERATOR) \
	  -DCMAKE_BUILD_TYPE=Debug -DCMAKE_CXX_FLAGS_DEBUG="$(SANITIZE_FLAGS)" \
	  -DTRAAD_SANITIZE=ON $(CMAKE_ARGS)

test-sanitize: configure-sanitize
	$(CMAKE) --build $(SANITIZE_BUILD) -j $(JOBS)
	$(CTEST) --test-dir $(SANITIZE_BUILD) --output-on-failure -j $(JOBS) $(CTEST_ARGS)

configure-bench:
	./scripts/install-deps.sh --bench
	$(CMAKE) -S . -B $(BENCH_BUILD) -G $(GENERATOR) -DCMAKE_BUILD_TYPE=Release \
	  -DTRAAD_BUILD_BENCHMARKS=ON -DTRAAD_NATIVE=ON \
	  -DTRAAD_BUILD_TESTS=OFF -DTRAAD_BUILD_EXAMPLES=OFF $(CMAKE_ARGS)

bench: configure-bench
	$(CMAKE) --build $(BENCH_BUILD) -j $(JOBS)
	bash bench/run.sh $(abspath $(BENCH_BUILD))

clean:
	rm -rf $(BUILD) $(SANITIZE_BUILD) $(BENCH_BUILD)
	-rmdir build 2>/dev/null || true
