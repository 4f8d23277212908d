#!/usr/bin/python3
"""Draws docs/img/ring_bptt.png from examples/ring_bptt's outputs: the norm of the BPTT gradient
∂J/∂θ against the horizon T over 10 episodes (mean ± std, and std/mean), and the return of each
training episode of truncated BPTT.

    build/release/examples/ring_bptt --study --out out/bptt
    build/release/examples/ring_bptt --out out/bptt
    /usr/bin/python3 examples/plot_ring_bptt.py [--out out/bptt]
"""
import argparse
import csv
import math
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="out/bptt")
    args = ap.parse_args()
    norms = {}
    with open(os.path.join(args.out, "bptt_horizon.csv")) as f:
        for row in csv.DictReader(f):
            norms.setdefault(int(row["horizon"]), []).append(float(row["gradient_norm"]))
    horizons = sorted(norms)
    mean = [sum(norms[t]) / len(norms[t]) for t in horizons]
    std = [math.sqrt(sum((x - m) ** 2 for x in norms[t]) / (len(norms[t]) - 1)) for t, m in zip(horizons, mean)]
    with open(os.path.join(args.out, "ring_bptt.curve.csv")) as f:
        curve = [(int(r["episode"]), float(r["return"])) for r in csv.DictReader(f)]

    fig, axes = plt.subplots(1, 3, figsize=(14, 3.8))
    kept = [(t, m, s) for t, m, s in zip(horizons, mean, std) if m > 0]
    axes[0].errorbar([k[0] for k in kept], [k[1] for k in kept], yerr=[k[2] for k in kept], marker="o", capsize=3)
    axes[0].set_xscale("log")
    axes[0].set_yscale("log")
    axes[0].set_xlabel("horizon T (steps of 0.1 s)")
    axes[0].set_ylabel("‖∂J/∂θ‖ (mean ± std over 10 episodes)")
    axes[1].plot([k[0] for k in kept], [k[2] / k[1] for k in kept], marker="o")
    axes[1].set_xscale("log")
    axes[1].set_xlabel("horizon T")
    axes[1].set_ylabel("std / mean over episodes")
    axes[2].plot([c[0] for c in curve], [c[1] for c in curve], marker=".")
    axes[2].set_xlabel("training episode (3000 steps each)")
    axes[2].set_ylabel("episode return")
    axes[2].set_title("truncated BPTT, linear policy")
    fig.tight_layout()
    path = os.path.join(ROOT, "docs", "img", "ring_bptt.png")
    fig.savefig(path, dpi=110)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
