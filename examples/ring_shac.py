#!/usr/bin/python3
"""SHAC against BPTT and PPO on FLOW's ring (docs/shac.md).

    /usr/bin/python3 examples/ring_shac.py run  [--build build/release] [--seeds 5] [--steps 240000]
    /usr/bin/python3 examples/ring_shac.py plot [--ppo out/rl_ring]

`run` trains every variant below for each seed with examples/ring_shac (one process at a time),
into out/shac/<variant>_s<seed>/ (curve CSV, policy, the printed table as stdout.txt), and
examples/figure_eight_shac with its defaults likewise (out/shac/f8_shac_s<seed>/).
`plot` reads them and PPO's curves of examples/ring_gradients.py (out/rl_ring/
ring_desired_eq_ppo_d0.00_s*.curve.csv: the training return of the stochastic policy, per
iteration of 60 000 steps), draws docs/img/ring_shac.png (return against environment steps
and wall time, and the actor's gradient norm) and prints the held-out table (mean ± std over
seeds of the trained policies' rows), and the figure-eight's.
"""
import argparse
import csv
import glob
import math
import os
import subprocess
import sys

VARIANTS = {
    # name: (label, flags)
    "shac_h32": ("SHAC, h = 32 (the paper's), γ = 0.99", ["--horizon", "32", "--gamma", "0.99", "--lr", "5e-4", "--eval-every", "80"]),
    "shac_h500": ("SHAC, h = 500, γ = 0.999", ["--horizon", "500", "--gamma", "0.999", "--lr", "1e-3", "--eval-every", "5"]),
    "bptt_h500": ("truncated BPTT, h = 500 (no critic)", ["--horizon", "500", "--gamma", "0.999", "--lr", "1e-3", "--eval-every", "5", "--no-critic"]),
    "bptt_episode": ("BPTT over whole episodes (3000 steps)", ["--bptt", "--gamma", "0.999", "--lr", "1e-3", "--eval-every", "1"]),
}
PPO_RETURN = 2432.5  # ring_ppo's mean return on the 10 held-out episodes (ring_shac --compare prints it)
# The figure-eight: SHAC with its own defaults (figure_eight_shac), printed as a table only.
FIGURE_EIGHT = {"f8_shac": ("SHAC, h = 32 (the defaults), figure-eight", [])}
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def run(args):
    jobs = [("ring_shac", name, ["--steps", str(args.steps)] + flags) for name, (_, flags) in VARIANTS.items()]
    jobs += [("figure_eight_shac", name, flags) for name, (_, flags) in FIGURE_EIGHT.items()]
    for program, name, flags in jobs:
        exe = os.path.join(args.build, "examples", program)
        for seed in range(1, args.seeds + 1):
            out = os.path.join("out", "shac", f"{name}_s{seed}")
            if os.path.exists(os.path.join(out, "stdout.txt")):
                continue  # resume
            os.makedirs(out, exist_ok=True)
            cmd = [exe, "--seed", str(seed), "--out", out] + flags
            print(" ".join(cmd), flush=True)
            text = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
            with open(os.path.join(out, "stdout.txt") + ".tmp", "w") as f:
                f.write(text)
            os.replace(os.path.join(out, "stdout.txt") + ".tmp", os.path.join(out, "stdout.txt"))


def read_csv(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def held_out_row(stdout):
    """The trained policy's row of ring_shac's table: spread -, fuel -, speed, return, collisions."""
    for line in stdout.splitlines():
        if line.startswith("trained ring_") or line.startswith("trained figure_eight_"):
            parts = line.split()
            return {"speed": float(parts[2]), "spread": float(parts[4].rstrip("%")), "fuel": float(parts[6].rstrip("%")),
                    "return": float(parts[7]), "collisions": int(parts[8])}
    raise ValueError("no trained row")


def first_reaching(points, level):
    """The first environment step count whose return is >= level, or None."""
    for steps, value in points:
        if value >= level:
            return steps
    return None


def mean_std(xs):
    m = sum(xs) / len(xs)
    s = math.sqrt(sum((x - m) ** 2 for x in xs) / (len(xs) - 1)) if len(xs) > 1 else 0.0
    return m, s


def plot(args):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(16, 4.6))
    level = 0.9 * PPO_RETURN
    print(f"| variant | runs | held-out return | spread reduction | fuel reduction | mean speed (m/s) | collisions | steps | wall time (s) | steps to a selection return of {level:.0f} (runs reaching it) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name, (label, _) in VARIANTS.items():
        runs = sorted(glob.glob(os.path.join("out", "shac", f"{name}_s*")))
        rows, curves = [], []
        for r in runs:
            stdout = os.path.join(r, "stdout.txt")
            if not os.path.exists(stdout):
                continue
            rows.append(held_out_row(open(stdout).read()))
            stem = "ring_bptt_episode" if name == "bptt_episode" else ("ring_truncated_bptt" if "--no-critic" in VARIANTS[name][1] else "ring_shac")
            curves.append(read_csv(os.path.join(r, stem + ".curve.csv")))
        if not rows:
            continue
        line = None
        for c in curves:
            pts = [(int(x["env_steps"]), float(x["seconds"]), float(x["selection_return"]), float(x["gradient_norm"]))
                   for x in c if x["selection_return"] not in ("nan", "")]
            kw = dict(color=line.get_color()) if line else dict(label=label)
            (line,) = axes[0].plot([p[0] for p in pts], [p[2] for p in pts], alpha=0.7, **kw)
            axes[1].plot([p[1] for p in pts], [p[2] for p in pts], alpha=0.7, color=line.get_color())
            axes[2].plot([int(x["env_steps"]) for x in c], [float(x["gradient_norm"]) for x in c], alpha=0.4,
                         color=line.get_color(), lw=0.6)
        stats = {k: mean_std([r[k] for r in rows]) for k in ("return", "spread", "fuel", "speed")}
        steps = int(curves[0][-1]["env_steps"])
        wall = mean_std([float(c[-1]["seconds"]) for c in curves])[0]
        reach = [first_reaching([((int(x["env_steps"]), float(x["seconds"])), float(x["selection_return"])) for x in c
                                 if x["selection_return"] not in ("nan", "")], level) for c in curves]
        reached = [r for r in reach if r is not None]
        reach_text = (f"{mean_std([r[0] for r in reached])[0]:.0f} steps, {mean_std([r[1] for r in reached])[0]:.0f} s "
                      f"({len(reached)}/{len(reach)})" if reached else f"not reached (0/{len(reach)})")
        print(f"| {label} | {len(rows)} | {stats['return'][0]:.0f} ± {stats['return'][1]:.0f} | {stats['spread'][0]:.1f} ± {stats['spread'][1]:.1f} % "
              f"| {stats['fuel'][0]:.1f} ± {stats['fuel'][1]:.1f} % | {stats['speed'][0]:.2f} ± {stats['speed'][1]:.2f} "
              f"| {sum(r['collisions'] for r in rows)} | {steps} | {wall:.0f} | {reach_text} |")

    # PPO and DiffPPO (δ = 0.1, symmetric offsets) of ring_gradients.py: their training returns.
    for stem, name, color in (("ppo_d0.00", "PPO", "k"), ("ppo_d0.10", "DiffPPO (δ = 0.1)", "tab:purple")):
        runs = sorted(glob.glob(os.path.join(args.ppo, f"ring_desired_eq_{stem}_s*.curve.csv")))
        reach_of_runs = []
        for k, path in enumerate(runs):
            c = read_csv(path)
            steps = [int(x["env_steps"]) for x in c]
            seconds, t = [], 0.0
            for x in c:
                t += 60000 / float(x["steps_per_second"])
                seconds.append(t)
            reach_of_runs.append(first_reaching([((int(x["env_steps"]), seconds[i]), float(x["mean_return"]))
                                                 for i, x in enumerate(c)], level))
            ret = [float(x["mean_return"]) for x in c]
            kw = dict(label=f"{name} (training return, stochastic policy; ring_gradients.py)") if k == 0 else {}
            axes[0].plot(steps, ret, color=color, alpha=0.35, lw=0.8, **kw)
            axes[1].plot(seconds, ret, color=color, alpha=0.35, lw=0.8)
        if runs:
            reached = [r for r in reach_of_runs if r is not None]
            print(f"{name} ({len(runs)} runs of {args.ppo}): training return (stochastic policy) first >= {level:.0f} "
                  + (f"after {mean_std([r[0] for r in reached])[0]:.0f} steps, {mean_std([r[1] for r in reached])[0]:.0f} s "
                     f"on average ({len(reached)}/{len(runs)} reach it)" if reached else f"in none of the {len(runs)} runs"))
    for ax in axes[:2]:
        ax.axhline(PPO_RETURN, color="k", ls="--", lw=0.8)
        ax.set_ylabel("return (selection episodes; PPO: training)")
    axes[0].text(2.2e4, 2480, "ring_ppo on the held-out episodes (2.4 M steps)", fontsize=8)
    axes[0].set_xscale("log")
    axes[0].set_xlabel("environment steps")
    axes[1].set_xscale("log")
    axes[1].set_xlabel("wall time, s (one core)")
    axes[2].set_xscale("log")
    axes[2].set_yscale("log")
    axes[2].set_xlabel("environment steps")
    axes[2].set_ylabel("‖∇L‖ of the actor before the clip (at 1)")
    axes[0].legend(fontsize=7, loc="lower right")
    for name, (label, _) in FIGURE_EIGHT.items():
        rows, curves = [], []
        for r in sorted(glob.glob(os.path.join("out", "shac", f"{name}_s*"))):
            if os.path.exists(os.path.join(r, "stdout.txt")):
                rows.append(held_out_row(open(os.path.join(r, "stdout.txt")).read()))
                curves.append(read_csv(os.path.join(r, "figure_eight_shac.curve.csv")))
        if rows:
            stats = {k: mean_std([r[k] for r in rows]) for k in ("return", "speed", "fuel")}
            wall = mean_std([float(c[-1]["seconds"]) for c in curves])[0]
            print(f"\n| {label} | {len(rows)} runs | held-out return {stats['return'][0]:.1f} ± {stats['return'][1]:.1f} "
                  f"| mean speed {stats['speed'][0]:.3f} ± {stats['speed'][1]:.3f} m/s | fuel reduction {stats['fuel'][0]:.1f} ± {stats['fuel'][1]:.1f} % "
                  f"| collisions {sum(r['collisions'] for r in rows)} | {curves[0][-1]['env_steps']} steps | {wall:.0f} s |")
    fig.suptitle("FLOW's ring (desired velocity, gate at 0): SHAC and BPTT through the simulator against PPO and DiffPPO")
    fig.tight_layout()
    os.makedirs(os.path.join(ROOT, "docs", "img"), exist_ok=True)
    fig.savefig(os.path.join(ROOT, "docs", "img", "ring_shac.png"), dpi=110)
    print("wrote docs/img/ring_shac.png")


def main():
    p = argparse.ArgumentParser()
    p.add_argument("command", choices=["run", "plot"])
    p.add_argument("--build", default="build/release")
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--steps", type=int, default=240000)
    p.add_argument("--ppo", default="out/rl_ring")
    a = p.parse_args()
    run(a) if a.command == "run" else plot(a)


if __name__ == "__main__":
    sys.exit(main())
