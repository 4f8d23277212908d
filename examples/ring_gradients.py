#!/usr/bin/python3
"""The paper's "effect of gradients" experiment redone where learning now succeeds, with the
batched learner at FLOW's per-iteration budget (examples/figure_eight_rl --preset flow: 20 whole
episodes per iteration, λ = 1): PPO and TRPO against DiffPPO and DiffTRPO with the symmetric and
the uphill (along ∂r/∂a) perturbation, several seeds each, on FLOW's ring (--env ring, the
default) or on the figure-eight from FLOW's start (--env figure_eight: its default start, FLOW's
reward).

    examples/ring_gradients.py run  --bin build/release/examples/figure_eight_rl [--env ring|figure_eight]
                                    [--delta-sweep] [--jobs 2] [--seeds 10]
                                    [--mpi K [--sweep-bin build/release/tools/traad-sweep]]
    examples/ring_gradients.py plot [--env ring|figure_eight] [--delta-sweep] [--out DIR]

`run` skips runs whose .eval.csv exists (an interrupted sweep resumes), then calls `plot`, which
writes docs/img/ring_effect_of_gradients.png (figure_eight_flow_effect_of_gradients.png) and the
generated table of docs/reproduction.md; `--delta-sweep` runs and draws the δ sweep instead
(<figure>_deltas.png and its own table). `--mpi K` runs the training runs as
`mpirun -n K traad-sweep OUT/sweep.txt` (docs/mpi.md).
"""
import argparse
import csv
import os

from figure_eight_rl import filled, first_reaching, mean_std, read_curve, smoothed
from generated_section import replace_generated
from sweep import add_mpi_arguments, run_commands

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
COMMON = ["--gate", "0", "--preset", "flow", "--eval-every", "4", "--threads", "1", "--quiet"]
# Per environment: steps per run, figure_eight_rl's flags, its files' stem prefix, the figure, the
# table's markers in docs/reproduction.md and the caption's description of a run.
ENVS = {
    "ring": dict(steps=1_200_000, args=["--env", "ring", "--reward", "desired_eq", "--log-std", "-1"] + COMMON,
                 prefix="ring_desired_eq", figure="ring_effect_of_gradients.png", title="ring",
                 marker="examples/ring_gradients.py",
                 caption="Ring, {steps} environment steps per run (20 iterations of 20 episodes)"),
    "figure_eight": dict(steps=1_500_000, args=["--env", "figure_eight"] + COMMON,
                         prefix="figure_eight", figure="figure_eight_flow_effect_of_gradients.png",
                         title="figure-eight from FLOW's start", marker="examples/ring_gradients.py --env figure_eight",
                         caption="Figure-eight from FLOW's start, {steps} environment steps per run "
                                 "(50 iterations of 20 episodes)"),
}
# (algorithm, δ, uphill)
VARIANTS = [("ppo", 0.0, False), ("ppo", 0.1, False), ("ppo", 0.1, True),
            ("trpo", 0.0, False), ("trpo", 0.2, False), ("trpo", 0.2, True)]
# --delta-sweep: the paper's δ values around those, symmetric ε, at the same budget (its own figure
# and table; the runs VARIANTS shares are not trained again).
DELTA_SWEEP = [("ppo", d, False) for d in (0.0, 0.05, 0.1, 0.2)] + [("trpo", d, False) for d in (0.0, 0.1, 0.2, 0.4)]


def variants(args):
    return DELTA_SWEEP if args.delta_sweep else VARIANTS


def marker(args):
    return ENVS[args.env]["marker"] + (" --delta-sweep" if args.delta_sweep else "")


def figure_name(args):
    figure = ENVS[args.env]["figure"]
    return figure.replace(".png", "_deltas.png") if args.delta_sweep else figure


def stem(env, algo, delta, uphill, seed):
    return f"{ENVS[env]['prefix']}_{algo}_d{delta:.2f}{'_up' if uphill else ''}_s{seed}"


def name(algo, delta, uphill):
    if delta == 0:
        return algo.upper()
    return f"Diff{algo.upper()} δ = {delta:g}" + (", uphill ε" if uphill else ", symmetric ε")


def run(args):
    env = ENVS[args.env]
    os.makedirs(args.out, exist_ok=True)
    todo = [(a, d, u, s) for a, d, u in variants(args) for s in range(1, args.seeds + 1)
            if not os.path.exists(os.path.join(args.out, stem(args.env, a, d, u, s) + ".eval.csv"))]
    run_commands([(stem(args.env, *job), [args.bin, "--algo", job[0], "--delta", str(job[1]), "--seed", str(job[3]),
                                          "--steps", str(env["steps"]), "--out", args.out] + env["args"] +
                   (["--uphill"] if job[2] else []))
                  for job in todo], args.jobs, args.mpi, args.sweep_bin, os.path.join(args.out, "sweep.txt"), args.mpirun)
    plot(args)


def plot(args):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    env = ENVS[args.env]
    curves, evals = {}, {}
    for algo, delta, uphill in variants(args):
        for seed in range(1, args.seeds + 1):
            base = os.path.join(args.out, stem(args.env, algo, delta, uphill, seed))
            if not os.path.exists(base + ".eval.csv"):
                continue
            steps, returns = read_curve(base + ".curve.csv")
            curves.setdefault((algo, delta, uphill), []).append((steps, smoothed(filled(returns), 3)))
            with open(base + ".eval.csv") as f:
                evals.setdefault((algo, delta, uphill), []).append(next(csv.DictReader(f)))

    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for ax, algo in zip(axes, ["ppo", "trpo"]):
        for (a, delta, uphill), runs in curves.items():
            if a != algo:
                continue
            steps = runs[0][0]
            stats = [mean_std([r[1][i] for r in runs]) for i in range(len(steps))]
            m, sd = [x[0] for x in stats], [x[1] for x in stats]
            (line,) = ax.plot(steps, m, label=name(a, delta, uphill), lw=2 if delta == 0 else 1.2,
                              color="black" if delta == 0 else None, ls="--" if uphill else "-")
            ax.fill_between(steps, [x - y for x, y in zip(m, sd)], [x + y for x, y in zip(m, sd)],
                            color=line.get_color(), alpha=0.12)
        ax.set_xlabel("environment steps")
        ax.set_ylabel("episode return (mean ± std over seeds)")
        ax.set_title(f"{algo.upper()} vs Diff{algo.upper()}, {env['title']} (FLOW preset, λ = 1)", fontsize=10)
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    figure = os.path.join(ROOT, "docs", "img", figure_name(args))
    fig.savefig(figure, dpi=110)
    print(f"wrote {figure}")

    rows = [env["caption"].format(steps=env["steps"]) + f", seeds 1–{args.seeds}; "
            "returns smoothed over 3 iterations; final = mean of the last 3 iterations. Evaluation: the best "
            "policy by selection return, 3 held-out episodes per seed (mean ± std over seeds).", "",
            "| variant | runs | final return | steps to 90 % of plain's improvement (seed-mean curve) | "
            "spread reduction | fuel reduction | mean speed (m/s) | collisions |",
            "|---|---|---|---|---|---|---|---|"]
    for algo in ["ppo", "trpo"]:
        plain = curves.get((algo, 0.0, False))
        level = None
        if plain:
            steps = plain[0][0]
            mean_curve = [mean_std([r[1][i] for r in plain])[0] for i in range(len(steps))]
            level = mean_curve[0] + 0.9 * (mean_curve[-1] - mean_curve[0])
        for a, delta, uphill in variants(args):
            if a != algo or (a, delta, uphill) not in curves:
                continue
            runs = curves[(a, delta, uphill)]
            steps = runs[0][0]
            mean_curve = [mean_std([r[1][i] for r in runs])[0] for i in range(len(steps))]
            finals = mean_std([sum(r[1][-3:]) / 3 for r in runs])
            reach = first_reaching(steps, mean_curve, level) if level is not None else float("nan")
            e = evals[(a, delta, uphill)]
            spread = mean_std([1 - float(x["speed_std"]) / float(x["idm_speed_std"]) for x in e])
            fuel = mean_std([1 - float(x["gallons_per_km"]) / float(x["idm_gallons_per_km"]) for x in e])
            speed = mean_std([float(x["mean_speed"]) for x in e])
            collisions = sum(int(x["collision"]) for x in e)
            reach_text = "not reached" if reach != reach else f"{reach:.0f}"
            rows.append(f"| {name(a, delta, uphill)} | {len(runs)} | {finals[0]:.0f} ± {finals[1]:.0f} | {reach_text} | "
                        f"{100 * spread[0]:.1f} ± {100 * spread[1]:.1f} % | {100 * fuel[0]:.1f} ± {100 * fuel[1]:.1f} % | "
                        f"{speed[0]:.2f} ± {speed[1]:.2f} | {collisions} |")
    replace_generated(os.path.join(ROOT, "docs", "reproduction.md"), f"<!-- generated by {marker(args)}: begin -->",
                      f"<!-- generated by {marker(args)}: end -->", rows)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    for command in ("run", "plot"):
        p = sub.add_parser(command)
        p.add_argument("--env", choices=sorted(ENVS), default="ring")
        p.add_argument("--out", help="default: out/rl_ring (ring), out/rl_figure_eight (figure_eight)")
        p.add_argument("--seeds", type=int, default=10)
        p.add_argument("--delta-sweep", action="store_true",
                       help="DiffPPO δ ∈ {0.05, 0.1, 0.2}, DiffTRPO δ ∈ {0.1, 0.2, 0.4}, symmetric ε, beside PPO and TRPO")
        if command == "run":
            p.add_argument("--bin", required=True)
            p.add_argument("--jobs", type=int, default=2)
            add_mpi_arguments(p)
    args = parser.parse_args()
    if args.out is None:
        args.out = os.path.join(ROOT, "out", "rl_ring" if args.env == "ring" else "rl_figure_eight")
    run(args) if args.command == "run" else plot(args)


if __name__ == "__main__":
    main()
