#!/usr/bin/python3
"""Speed over time of every vehicle, baseline student vs TrAAD student, per environment.

    examples/plot_traffic_aware_distill.py [--trace out/distill/trace] [--img docs/img]

Reads <trace>/<env>_baseline.trace.csv and <trace>/<env>_traad.trace.csv (written by
`traffic_aware_distill --trace <trace>`: t, vehicle, v, controlled; one evaluation seed, the
same for both students) and draws, per environment, two panels side by side: the speed of each
vehicle over time (grey), the controlled vehicle's (red) and the fleet's mean (black). Writes
<img>/distill_speed_ring.png and <img>/distill_speed_figure_eight.png; an environment without
both traces is skipped.
"""
import argparse
import csv
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
# (file prefix written by the example, image suffix, title)
ENVS = [("ring", "ring", "ring"), ("figure-eight", "figure_eight", "figure-eight")]
PANELS = [("baseline", "baseline student (cloned from IDM)"), ("traad", "TrAAD student (distilled from the teacher)")]


def read_trace(path):
    """{vehicle: ([t], [v])}, the controlled vehicle's index."""
    series, controlled = {}, None
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            i = int(row["vehicle"])
            ts, vs = series.setdefault(i, ([], []))
            ts.append(float(row["t"]))
            vs.append(float(row["v"]))
            if row["controlled"] == "1":
                controlled = i
    return series, controlled


def plot_env(trace_dir, prefix, suffix, title, img_dir):
    paths = [os.path.join(trace_dir, f"{prefix}_{method}.trace.csv") for method, _ in PANELS]
    if not all(os.path.exists(p) for p in paths):
        print(f"plot_traffic_aware_distill: no traces for {prefix} in {trace_dir}, skipped")
        return None
    traces = [read_trace(p) for p in paths]
    v_max = max(max(vs) for series, _ in traces for _, vs in series.values())
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.2), dpi=120, sharey=True)
    for ax, (series, controlled), (_, label) in zip(axes, traces, PANELS):
        t0 = min(ts[0] for ts, _ in series.values())
        for i, (ts, vs) in sorted(series.items()):
            if i != controlled:
                ax.plot([t - t0 for t in ts], vs, color="0.6", lw=0.4, alpha=0.55)
        ts = series[next(iter(series))][0]
        n = len(series)
        mean = [sum(series[i][1][k] for i in series) / n for k in range(len(ts))]
        fleet_mean = sum(mean) / len(mean)
        ax.plot([t - t0 for t in ts], mean, color="black", lw=1.5, label="mean of all vehicles")
        if controlled is not None:
            cts, cvs = series[controlled]
            ax.plot([t - t0 for t in cts], cvs, color="tab:red", lw=1.6, label="the controlled vehicle (the student drives)")
        ax.plot([], [], color="0.6", lw=1.0, label=f"each of the other {n - 1} vehicles (IDM)")
        ax.set_title(f"{label}: fleet mean {fleet_mean:.2f} m/s", fontsize=11)
        ax.set_xlabel("time in the evaluated episode, after any warm-up (s)")
        ax.set_ylim(0.0, 1.05 * v_max)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("speed (m/s)")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=9, frameon=False)
    fig.suptitle(f"Speed of every vehicle on the {title} ({len(traces[0][0])} vehicles, 1 controlled), "
                 "one evaluation seed, the same for both", fontsize=12)
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    os.makedirs(img_dir, exist_ok=True)
    image = os.path.join(img_dir, f"distill_speed_{suffix}.png")
    fig.savefig(image)
    plt.close(fig)
    print(f"wrote {image}")
    return image


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--trace", default=os.path.join(ROOT, "out", "distill", "trace"))
    p.add_argument("--img", default=os.path.join(ROOT, "docs", "img"))
    args = p.parse_args()
    images = [plot_env(args.trace, prefix, suffix, title, args.img) for prefix, suffix, title in ENVS]
    if not any(images):
        sys.exit(f"plot_traffic_aware_distill: no traces in {args.trace}")


if __name__ == "__main__":
    main()
