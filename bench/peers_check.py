#!/usr/bin/env python3
"""bench/limits' reference loops side by side with an independent peer's hand-written loops.

The peer is a stand-alone Google Benchmark program outside this repository (`bench_native`:
a hand-written forward loop, a structure-of-arrays compact Jacobian and a 100-step VJP chain of
the same explicit-Euler IDM step). This script runs both programs in interleaved rounds, pinned
to one core, and writes the minimum over the rounds of each timing (these VMs only ever add
time) to a JSON file that bench/report.py turns into the "Limits: the reference loops against a
peer" section of docs/benchmarks.md:

    bench/peers_check.py <peer bench_native> <bench build>/bench/limits bench/results/peers_check.json
"""
import json
import os
import pathlib
import subprocess
import sys
import time

# (what, peer's benchmark, traad's reference loop in bench/limits)
PAIRS = [("forward step", f"BM_a_step/{n}", f"limit_forward/{n}") for n in (64, 512, 4096)] + \
        [("step + compact Jacobian", f"BM_c_compact_soa_simd/{n}", f"limit_jacobian/{n}") for n in (64, 512, 4096)] + \
        [("gradient through 100 steps (record + VJP chain)", "BM_chain_analytic_vjp/512/100", "limit_chain/512")]
ROUNDS = 3
CORE = "1"


def run(exe: str, names: list[str]) -> dict[str, float]:
    """One run of `exe` over the named benchmarks: name -> real time in ns."""
    pattern = "^(" + "|".join(names) + ")$"
    out = subprocess.run(["taskset", "-c", CORE, exe, f"--benchmark_filter={pattern}", "--benchmark_min_time=0.2",
                          "--benchmark_format=json"], check=True, capture_output=True, text=True).stdout
    scale = {"ns": 1.0, "us": 1e3, "ms": 1e6, "s": 1e9}
    return {b["run_name"]: b["real_time"] * scale[b["time_unit"]] for b in json.loads(out)["benchmarks"]}


def main() -> None:
    peer, limits, dst = sys.argv[1], sys.argv[2], pathlib.Path(sys.argv[3])
    best: dict[str, float] = {}
    load_start = os.getloadavg()
    for _ in range(ROUNDS):  # interleaved: the peer, then traad's loops, per round
        for exe, names in ((peer, [p for _, p, _ in PAIRS]), (limits, [r for _, _, r in PAIRS])):
            for name, t in run(exe, names).items():
                best[name] = min(best.get(name, t), t)
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                            cwd=pathlib.Path(__file__).parent).stdout.strip() or "unknown"
    rows = [{"work": w, "peer": p, "traad_reference": r, "peer_ns": best.get(p), "traad_reference_ns": best.get(r)}
            for w, p, r in PAIRS]
    dst.write_text(json.dumps({"context": {"date": time.strftime("%Y-%m-%dT%H:%M:%S"), "commit": commit,
                                           "loadavg_start": " ".join(f"{x:.2f}" for x in load_start),
                                           "loadavg_end": " ".join(f"{x:.2f}" for x in os.getloadavg()),
                                           "rounds": ROUNDS, "core": CORE},
                               "pairs": rows}, indent=2) + "\n")
    for row in rows:
        print(f"{row['work']:50s} {row['peer']:32s} {row['peer_ns']:12.1f} ns   {row['traad_reference']:18s} "
              f"{row['traad_reference_ns']:12.1f} ns   ratio {row['traad_reference_ns'] / row['peer_ns']:.2f}")


if __name__ == "__main__":
    main()
