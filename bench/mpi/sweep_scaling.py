#!/usr/bin/python3
"""The distributed sweep at 1 and 2 (or more) ranks (docs/mpi.md, "Scaling"), not a test:

    bench/mpi/sweep_scaling.py --bin build/release/examples/figure_eight_rl \
        --sweep-bin build/release/tools/traad-sweep [--ranks 1,2] [--runs 8] [--out out/mpi_scaling]

writes a sweep file of `--runs` figure_eight_rl runs on the figure-eight (PPO and TRPO, seeds
1, 2, …, of 10 to 24 iterations of 2048 steps, so that they differ in length, longest first),
runs it with `mpirun -n K traad-sweep` into OUT/K/ for every K, and prints the wall time,
speed-up and efficiency against the smallest K, and the ranks' busy time. It then checks that every
run's policy, evaluation and learning curve are the same for every K (the curve without its
steps_per_second column, which is wall-clock).
"""
import argparse
import csv
import os
import shutil
import subprocess
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "examples"))
from sweep import mpirun_command, write_sweep_file  # noqa: E402


def runs(binary, out, count):
    for k in range(count):
        algo = "ppo" if k % 2 == 0 else "trpo"
        iterations = 24 - (14 * k) // max(1, count - 1)
        yield (f"{algo}_s{k + 1}", [binary, "--env", "figure_eight", "--algo", algo, "--seed", str(k + 1), "--steps",
                                    str(2048 * iterations), "--gate", "0", "--out", out, "--quiet"])


def curve_without_clock(path):
    with open(path) as f:
        return [{k: v for k, v in row.items() if k != "steps_per_second"} for row in csv.DictReader(f)]


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--bin", required=True)
    p.add_argument("--sweep-bin", required=True)
    p.add_argument("--ranks", default="1,2")
    p.add_argument("--runs", type=int, default=8)
    p.add_argument("--out", default="out/mpi_scaling")
    args = p.parse_args()
    ranks = [int(k) for k in args.ranks.split(",")]
    walls = {}
    for k in ranks:
        out = os.path.join(args.out, str(k))
        shutil.rmtree(out, ignore_errors=True)
        os.makedirs(out)
        sweep = os.path.join(out, "sweep.txt")
        write_sweep_file(list(runs(args.bin, out, args.runs)), sweep)
        start = time.time()
        done = subprocess.run(mpirun_command(k, args.sweep_bin, sweep), capture_output=True, text=True)
        walls[k] = time.time() - start
        if done.returncode != 0:
            sys.exit(f"traad-sweep on {k} ranks failed:\n{done.stdout}\n{done.stderr}")
        busy = [line.strip() for line in done.stdout.splitlines() if "busy" in line]
        print(f"K = {k}: {walls[k]:.1f} s wall; " + "; ".join(busy), flush=True)
    base = min(ranks)
    print(f"{'K':>3} {'wall (s)':>9} {'speed-up':>9} {'efficiency':>10}")
    for k in ranks:
        s = walls[base] / walls[k] * base
        print(f"{k:>3} {walls[k]:9.1f} {s:9.2f} {s / k:10.2f}")
    for label, _ in runs(args.bin, "", args.runs):
        algo, seed = label.split("_s")
        stem = f"figure_eight_{algo}_d0.00_s{seed}"  # figure_eight_rl's output stem
        a = os.path.join(args.out, str(base), stem)
        for k in ranks:
            b = os.path.join(args.out, str(k), stem)
            same = (open(a + ".policy.txt").read() == open(b + ".policy.txt").read() and
                    open(a + ".eval.csv").read() == open(b + ".eval.csv").read() and
                    curve_without_clock(a + ".curve.csv") == curve_without_clock(b + ".curve.csv"))
            if not same:
                sys.exit(f"run {stem}: the outputs on {base} and {k} ranks differ")
    print(f"every run's policy, evaluation and curve (but its wall-clock column) are the same for K = {args.ranks}")


if __name__ == "__main__":
    main()
