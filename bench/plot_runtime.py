#!/usr/bin/env python3
"""The paper's runtime figure from the benchmark JSON.

Usage: python3 bench/plot_runtime.py <results dir> <img dir>
Reads paper_runtime.json (total time of I iterations, C++), step_jacobian.json and
eigen_autodiff_step.json (per-step times) and torch.json (PyTorch), and writes
  runtime_vs_iterations.png  runtime (s) over the number of iterations, one panel per N, log axes
  runtime_vs_n.png           cost of one step + Jacobian over N: linear vs quadratic growth
Combinations a benchmark skipped as too slow are extrapolated from the per-step time and drawn
dashed; measured points are drawn solid with markers.
"""
import json
import pathlib
import sys
from collections import defaultdict

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

LABELS = {
    "analytic": "traad Analytic (structured)",
    "dual": "traad Dual (vehicle-local)",
    "coloured_dual": "traad ColouredDual",
    "finite_diff": "traad FiniteDifference",
    "dense_analytic": "dense 2N×2N analytic (paper)",
    "dense_dual": "traad DenseDual (2N dirs)",
    "eigen_coloured": "Eigen AutoDiffScalar (coloured)",
    "eigen_dense": "Eigen AutoDiffScalar (2N dirs)",
    "torch": "PyTorch autograd.jacobian",
}
TO_SECONDS = {"ns": 1e-9, "us": 1e-6, "ms": 1e-3, "s": 1.0}
ITERATIONS = [1, 10, 100, 1000, 10000]
SIZES = [8, 64, 512, 4096]


def load(path: pathlib.Path):
    if not path.exists():
        return []
    return [b for b in json.loads(path.read_text())["benchmarks"] if b.get("run_type", "iteration") == "iteration"]


def seconds(b) -> float:
    return b["real_time"] * TO_SECONDS[b["time_unit"]]


def main() -> None:
    results, img = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2])
    img.mkdir(parents=True, exist_ok=True)
    totals = defaultdict(dict)  # (method, N) -> I -> s
    per_step = defaultdict(dict)  # method -> N -> s
    for b in load(results / "paper_runtime.json") + load(results / "torch.json"):
        parts = b["name"].split("/")
        if parts[0] == "total":
            totals[(parts[1], int(parts[2]))][int(parts[3])] = seconds(b)
    for b in load(results / "step_jacobian.json") + load(results / "eigen_autodiff_step.json"):
        method, n = b["name"].split("/")[:2]
        per_step[method][int(n)] = seconds(b)
    for b in load(results / "torch.json"):
        method, n = b["name"].split("/")[:2]
        if method == "torch_jacobian":
            per_step["torch"][int(n)] = seconds(b)

    methods = [m for m in LABELS if any((m, n) in totals or n in per_step.get(m, {}) for n in SIZES)]
    colours = {m: plt.cm.tab10(i) for i, m in enumerate(LABELS)}

    fig, axes = plt.subplots(1, len(SIZES), figsize=(4.2 * len(SIZES), 4.2), sharey=True, dpi=110)
    for ax, n in zip(axes, SIZES):
        for m in methods:
            measured = totals.get((m, n), {})
            xs = sorted(measured)
            if xs:
                ax.plot(xs, [measured[i] for i in xs], "o-", color=colours[m], label=LABELS[m], ms=4)
            step = per_step.get(m, {}).get(n)
            missing = [i for i in ITERATIONS if i not in measured]
            if step and missing:
                base_i = xs[-1] if xs else 0
                base_t = measured[base_i] if xs else 0.0
                ex = ([base_i] if xs else []) + [i for i in missing if i > base_i]
                ax.plot(ex, [base_t + (i - base_i) * step for i in ex], "--", color=colours[m],
                        label=None if xs else LABELS[m] + " (extrapolated)")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_title(f"N = {n} vehicles")
        ax.set_xlabel("number of iterations")
        ax.grid(True, which="major", alpha=0.3)
    axes[0].set_ylabel("runtime (s)")
    handles, labels = axes[0].get_legend_handles_labels()
    for ax in axes[1:]:
        for h, l in zip(*ax.get_legend_handles_labels()):
            if l not in labels:
                handles.append(h)
                labels.append(l)
    fig.legend(handles, labels, loc="lower center", ncol=5, fontsize=8, frameon=False)
    fig.suptitle("One IDM step plus its Jacobian, repeated: analytic vs automatic differentiation "
                 "(dashed: extrapolated from the per-step time)")
    fig.tight_layout(rect=(0, 0.1, 1, 0.95))
    fig.savefig(img / "runtime_vs_iterations.png")

    fig, ax = plt.subplots(figsize=(7, 5), dpi=110)
    for m in ["forward"] + methods:
        row = per_step.get(m, {})
        ns = sorted(row)
        if ns:
            ax.plot(ns, [row[k] for k in ns], "o-", color=colours.get(m, "k"), label=LABELS.get(m, "forward step only"))
    ref_n = [8, 4096]
    ax.plot(ref_n, [1e-8 * k / 8 for k in ref_n], ":", color="grey", label="∝ N")
    ax.plot(ref_n, [1e-7 * (k / 8) ** 2 for k in ref_n], "-.", color="grey", label="∝ N²")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("number of vehicles N")
    ax.set_ylabel("time per step + Jacobian (s)")
    ax.set_title("Cost of one step and its Jacobian over N")
    ax.grid(True, which="major", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(img / "runtime_vs_n.png")
    print(f"wrote {img / 'runtime_vs_iterations.png'} and {img / 'runtime_vs_n.png'}")


if __name__ == "__main__":
    main()
