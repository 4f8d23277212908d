#!/usr/bin/env python3
"""A/B of two builds of the same Google Benchmark programs, from their JSON outputs.

    bench/ab_compare.py --before sj_before_*.json --after sj_after_*.json

Each benchmark's time is the minimum over the files of one side (rounds run interleaved, A B A B
…, on one pinned core, so a slow moment of the machine hits both sides); the table gives both
minima in ns and after/before (< 1: the new build is faster). docs/architecture.md's A/B of the
single-stage driver was made this way (its commands are there).
"""
import argparse
import json
import sys


def minima(paths):
    best = {}
    for path in paths:
        with open(path) as f:
            data = json.load(f)
        for b in data["benchmarks"]:
            if b.get("run_type", "iteration") != "iteration":
                continue
            scale = {"ns": 1.0, "us": 1e3, "ms": 1e6, "s": 1e9}[b.get("time_unit", "ns")]
            t = b["real_time"] * scale
            best[b["name"]] = min(best.get(b["name"], float("inf")), t)
    return best


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--before", nargs="+", required=True, help="JSON files of the old build")
    p.add_argument("--after", nargs="+", required=True, help="JSON files of the new build")
    a = p.parse_args()
    before, after = minima(a.before), minima(a.after)
    names = [n for n in before if n in after]
    if not names:
        sys.exit("ab_compare.py: no benchmark in both sets")
    print("| benchmark | before (ns) | after (ns) | after/before |")
    print("|---|---:|---:|---:|")
    for n in names:
        print(f"| `{n}` | {before[n]:.1f} | {after[n]:.1f} | {after[n] / before[n]:.3f} |")


if __name__ == "__main__":
    main()
