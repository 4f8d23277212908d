#!/usr/bin/env python3
"""Space-time diagram of out/ring_waves.csv (written by the ring_waves example).

Usage: python3 examples/plot_ring_waves.py [csv] [png]   (defaults: out/ring_waves.csv, out/ring_waves.png)
Each vehicle's wrapped position over time, coloured by speed: the stop-and-go wave shows as
dark bands travelling backwards against the traffic.
"""
import csv
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main() -> None:
    src = sys.argv[1] if len(sys.argv) > 1 else "out/ring_waves.csv"
    dst = sys.argv[2] if len(sys.argv) > 2 else "out/ring_waves.png"
    t, x, v = [], [], []
    with open(src, newline="") as f:
        for row in csv.DictReader(f):
            t.append(float(row["t"]))
            x.append(float(row["x"]))
            v.append(float(row["v"]))
    fig, ax = plt.subplots(figsize=(9, 4.5), dpi=120)
    sc = ax.scatter(t, x, c=v, s=0.4, cmap="viridis", vmin=0.0, rasterized=True)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("position on the ring (m)")
    ax.set_title("22 IDM vehicles on a 260 m ring (traad, explicit Euler, dt = 0.1 s)")
    fig.colorbar(sc, ax=ax, label="speed (m/s)")
    fig.tight_layout()
    fig.savefig(dst)
    print(f"wrote {dst}")


if __name__ == "__main__":
    main()
