#!/usr/bin/env bash
# Runs every benchmark program of a bench build, keeps their JSON under bench/results/ and
# regenerates docs/benchmarks.md from it (bench/report.py). Called by `make bench`.
#
#   bench/run.sh <bench build dir>        BENCH_QUICK=1 for a short run (min time 0.05 s)
set -euo pipefail
build=${1:?usage: bench/run.sh <bench build dir>}
here=$(cd "$(dirname "$0")" && pwd)
results="$here/results"
mkdir -p "$results"
min_time=${BENCH_MIN_TIME:-0.3}
[ "${BENCH_QUICK:-0}" = 1 ] && min_time=0.05

lscpu | sed -n 's/^Model name: *//p' | head -1 > "$results/machine.txt"
nproc >> "$results/machine.txt"

for exe in "$build"/bench/*; do
  [ -x "$exe" ] && [ -f "$exe" ] || continue
  name=$(basename "$exe")
  # The environments' steps/s (issue 6's target) on a shared machine: the median of 5 repetitions;
  # the model × integrator throughput table: the median of 3.
  repetitions=1
  [ "$name" = env_step ] && repetitions=5
  [ "$name" = forward_throughput ] && repetitions=3
  echo "== $name (min time ${min_time} s, ${repetitions} repetition(s))"
  "$exe" --benchmark_min_time="$min_time" --benchmark_repetitions="$repetitions" \
    --benchmark_out="$results/$name.json" --benchmark_out_format=json
done

# The paper's own baseline: PyTorch autograd on the same step (python3-torch, installed by
# `make bench`). glibc's huge pages make PyTorch several times faster on these VMs.
if /usr/bin/python3 -c "import torch" 2>/dev/null; then
  echo "== torch_idm.py"
  quick_flag=""
  [ "${BENCH_QUICK:-0}" = 1 ] && quick_flag="--quick"
  GLIBC_TUNABLES=glibc.malloc.hugetlb=1 /usr/bin/python3 "$here/torch_idm.py" "$results/torch.json" $quick_flag
else
  echo "== PyTorch not installed: skipping the torch baseline"
fi

# FLOW's path: SUMO stepped over TraCI on the ring of bench/env_step.cpp (sumo, sumo-tools).
if /usr/bin/python3 -c "import sys; sys.path.append('/usr/share/sumo/tools'); import traci" 2>/dev/null; then
  echo "== traci_ring.py"
  quick_flag=""
  [ "${BENCH_QUICK:-0}" = 1 ] && quick_flag="--quick"
  /usr/bin/python3 "$here/traci_ring.py" "$results/traci.json" $quick_flag
else
  echo "== traci (sumo-tools) not installed: skipping the TraCI baseline"
fi

# traad against SUMO from the command line on the same rings, IDM and Krauss (sumo, netconvert).
if command -v sumo >/dev/null && command -v netconvert >/dev/null && [ -x "$build/bench/forward_throughput" ]; then
  echo "== sumo_throughput.py"
  quick_flag=""
  [ "${BENCH_QUICK:-0}" = 1 ] && quick_flag="--quick"
  /usr/bin/python3 "$here/sumo_throughput.py" "$build" --out "$results/sumo_comparison.json" $quick_flag
else
  echo "== sumo/netconvert not installed: skipping the SUMO comparison"
fi

/usr/bin/python3 "$here/plot_runtime.py" "$results" "$here/../docs/img"
/usr/bin/python3 "$here/report.py" "$results" "$here/../docs/benchmarks.md"
if [ -f "$results/cvodes.json" ]; then
  /usr/bin/python3 "$here/cvodes_report.py" "$results/cvodes.json" "$here/../docs/cvodes.md"
fi
