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

commit=$(git -C "$here/.." rev-parse --short HEAD 2>/dev/null || echo unknown)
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
  # limits: traad against its hand-written loops, the minimum of 5 (bench/report.py).
  [ "$name" = limits ] && repetitions=5
  # closed_loop and rollout_gradient: the timed benchmarks here, their memory runs below, each in
  # its own process (max RSS is a process's peak), merged into one JSON.
  filter="."
  memory_prefix="" memory_runs=""
  if [ "$name" = closed_loop ]; then
    filter="^closed_loop_(forward|reverse)" memory_prefix=closed_loop_memory
    memory_runs="10000/1000/0 10000/1000/1 10000/10000/1"
  elif [ "$name" = rollout_gradient ]; then
    # T = N = 10^5 with checkpoints takes about two minutes; BENCH_QUICK leaves it out.
    filter="-^rollout_memory" memory_prefix=rollout_memory
    memory_runs="10000/10000/0 10000/10000/1"
    [ "${BENCH_QUICK:-0}" = 1 ] || memory_runs="$memory_runs 100000/100000/1"
  fi
  echo "== $name (min time ${min_time} s, ${repetitions} repetition(s))"
  "$exe" --benchmark_min_time="$min_time" --benchmark_repetitions="$repetitions" \
    --benchmark_filter="$filter" --benchmark_context=commit="$commit" \
    --benchmark_context=loadavg="$(cut -d' ' -f1-3 /proc/loadavg)" \
    --benchmark_out="$results/$name.json" --benchmark_out_format=json
  if [ -n "$memory_prefix" ]; then
    parts=()
    for run in $memory_runs; do
      part="$results/${memory_prefix}_${run//\//_}.json"
      "$exe" --benchmark_filter="^$memory_prefix/$run/" --benchmark_context=commit="$commit" \
        --benchmark_out="$part" --benchmark_out_format=json
      parts+=("$part")
    done
    python3 - "$results/$name.json" "${parts[@]}" <<'MERGE'
import json, pathlib, sys
out = pathlib.Path(sys.argv[1])
data = json.loads(out.read_text())
for part in sys.argv[2:]:
    data["benchmarks"] += json.loads(pathlib.Path(part).read_text())["benchmarks"]
    pathlib.Path(part).unlink()
out.write_text(json.dumps(data, indent=2))
MERGE
  fi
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
# docs/cvodes.md first: report.py copies its benchmark block into docs/benchmarks.md.
if [ -f "$results/cvodes.json" ]; then
  /usr/bin/python3 "$here/cvodes_report.py" "$results/cvodes.json" "$here/../docs/cvodes.md"
fi
/usr/bin/python3 "$here/report.py" "$results" "$here/../docs/benchmarks.md"
