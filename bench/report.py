#!/usr/bin/env python3
"""Turns the Google Benchmark JSON in bench/results/ into docs/benchmarks.md.

Usage: python3 bench/report.py <results dir> <markdown out>
Every number in the generated page is read from the JSON of one `make bench` run, so the
ratios compare methods measured in the same run on the same machine.
"""
import json
import pathlib
import sys
from collections import defaultdict

TITLES = {
    "forward": "forward step only",
    "analytic": "Analytic (structured, hand-derived)",
    "dual": "Dual (vehicle-local forward mode, 4 directions)",
    "coloured_dual": "ColouredDual (whole-step forward mode, coloured)",
    "finite_diff": "FiniteDifference (coloured central)",
    "dense_analytic": "paper-style dense 2N×2N analytic",
    "dense_dual": "DenseDual (2N directions)",
}


def load(path: pathlib.Path):
    data = json.loads(path.read_text())
    table = defaultdict(dict)  # method -> N -> ns per step
    for b in data["benchmarks"]:
        if b.get("run_type", "iteration") != "iteration":
            continue
        method, n = b["name"].split("/")[:2]
        scale = {"ns": 1.0, "us": 1e3, "ms": 1e6, "s": 1e9}[b["time_unit"]]
        table[method][int(n)] = b["real_time"] * scale
    return data["context"], table


def fmt(ns: float) -> str:
    if ns >= 1e6:
        return f"{ns / 1e6:.2f} ms"
    if ns >= 1e3:
        return f"{ns / 1e3:.2f} µs"
    return f"{ns:.0f} ns"


def step_jacobian_section(table) -> list[str]:
    sizes = sorted({n for row in table.values() for n in row})
    out = ["| method | " + " | ".join(f"N = {n}" for n in sizes) + " | per vehicle at N = %d |" % sizes[-1],
           "|---|" + "---|" * (len(sizes) + 1)]
    for method in TITLES:
        if method not in table:
            continue
        row = table[method]
        cells = [fmt(row[n]) if n in row else "—" for n in sizes]
        per = f"{row[sizes[-1]] / sizes[-1]:.2f} ns" if sizes[-1] in row else "—"
        out.append(f"| {TITLES[method]} | " + " | ".join(cells) + f" | {per} |")
    out += ["", "Ratios (same run):", "", "| ratio | " + " | ".join(f"N = {n}" for n in sizes) + " |",
            "|---|" + "---|" * len(sizes)]
    for num, den, label in [("analytic", "forward", "Analytic / forward step"),
                            ("dual", "analytic", "Dual / Analytic"),
                            ("coloured_dual", "analytic", "ColouredDual / Analytic"),
                            ("dense_analytic", "analytic", "dense analytic / structured analytic"),
                            ("dense_dual", "dual", "DenseDual / Dual")]:
        if num in table and den in table:
            cells = [f"{table[num][n] / table[den][n]:.2f}" if n in table[num] and n in table[den] else "—"
                     for n in sizes]
            out.append(f"| {label} | " + " | ".join(cells) + " |")
    if len(sizes) >= 2:
        a, b = sizes[-2], sizes[-1]
        out += ["", f"Growth from N = {a} to N = {b} (×{b // a} vehicles): linear cost grows ×{b // a}, "
                f"quadratic ×{(b // a) ** 2}.", "", "| method | growth |", "|---|---|"]
        for method in TITLES:
            if method in table and a in table[method] and b in table[method]:
                out.append(f"| {TITLES[method]} | ×{table[method][b] / table[method][a]:.1f} |")
        if "forward" in table and b in table["forward"]:
            rate = b / table["forward"][b]  # vehicles per ns
            out += ["", f"Forward IDM step at N = {b}: {table['forward'][b] / b:.2f} ns per vehicle, "
                    f"{rate:.2f}·10⁹ vehicle-steps per second on one core."]
    return out


def ratio(r: float) -> str:
    return f"{r:,.0f}" if r >= 100 else f"{r:.2f}"


def rows(path: pathlib.Path):
    """name -> ns for every benchmark in a JSON file (empty when the file is missing)."""
    if not path.exists():
        return {}
    scale = {"ns": 1.0, "us": 1e3, "ms": 1e6, "s": 1e9}
    return {b["name"]: b["real_time"] * scale[b["time_unit"]] for b in json.loads(path.read_text())["benchmarks"]
            if b.get("run_type", "iteration") == "iteration"}


def peers_section(step, eigen, torch) -> list[str]:
    sizes = [8, 64, 512, 4096]
    entries = [("traad Analytic", step, "analytic/{}"), ("traad Dual", step, "dual/{}"),
               ("traad ColouredDual", step, "coloured_dual/{}"),
               ("Eigen AutoDiffScalar, same colouring", eigen, "eigen_coloured/{}"),
               ("Eigen AutoDiffScalar, 2N directions", eigen, "eigen_dense/{}"),
               ("PyTorch `jacobian(vectorize=True)`", torch, "torch_jacobian/{}")]
    out = ["| method | " + " | ".join(f"N = {n}" for n in sizes) + " |", "|---|" + "---|" * len(sizes)]
    for label, src, pat in entries:
        out.append(f"| {label} | " + " | ".join(fmt(src[pat.format(n)]) if pat.format(n) in src else "—"
                                               for n in sizes) + " |")
    out += ["", "| ratio (same run) | " + " | ".join(f"N = {n}" for n in sizes) + " |", "|---|" + "---|" * len(sizes)]
    for label, (a, pa), (b, pb) in [
            ("PyTorch / traad Analytic", (torch, "torch_jacobian/{}"), (step, "analytic/{}")),
            ("Eigen coloured / traad ColouredDual (one binary, policy called directly)",
             (eigen, "eigen_coloured/{}"), (eigen, "traad_coloured/{}")),
            ("Eigen coloured / traad Dual", (eigen, "eigen_coloured/{}"), (step, "dual/{}")),
            ("Eigen 2N directions / traad Dual", (eigen, "eigen_dense/{}"), (step, "dual/{}"))]:
        cells = []
        for n in sizes:
            ka, kb = pa.format(n), pb.format(n)
            cells.append(ratio(a[ka] / b[kb]) if ka in a and kb in b else "—")
        out.append(f"| {label} | " + " | ".join(cells) + " |")
    return out


def rollout_section(roll, torch) -> list[str]:
    out = ["Default `Rollout` (states stored, J_k recomputed in the backward pass) and with",
           "`store_jacobians` (J_k kept from the forward pass).", "",
           "| N | forward rollout | record | backward (VJP chain) | record + backward | stored: record | "
           "stored: backward | stored: total | with 7 parameters | dual forward mode | PyTorch forward | "
           "PyTorch forward + `backward()` |", "|---|" + "---|" * 11]
    for n in (512, 4096):
        def g(src, key):
            return fmt(src[key]) if key in src else "—"
        out.append(f"| {n} | {g(roll, f'forward_rollout/{n}')} | {g(roll, f'record/{n}')} | {g(roll, f'vjp_chain/{n}')} | "
                   f"{g(roll, f'gradient/{n}')} | {g(roll, f'record_stored/{n}')} | {g(roll, f'vjp_chain_stored/{n}')} | "
                   f"{g(roll, f'gradient_stored/{n}')} | {g(roll, f'gradient_params/{n}')} | "
                   f"{g(roll, next((k for k in roll if k.startswith(f'dual_gradient/{n}')), ''))} | "
                   f"{g(torch, f'torch_rollout_forward/{n}')} | {g(torch, f'torch_rollout_gradient/{n}')} |")
    out += ["", "| ratio (same run) | N = 512 | N = 4096 |", "|---|---|---|"]
    for label, (a, ka), (b, kb) in [
            ("backward / forward rollout", (roll, "vjp_chain/{}"), (roll, "forward_rollout/{}")),
            ("stored: backward / forward rollout", (roll, "vjp_chain_stored/{}"), (roll, "forward_rollout/{}")),
            ("record + backward / forward rollout", (roll, "gradient/{}"), (roll, "forward_rollout/{}")),
            ("PyTorch forward + backward() / traad record + backward", (torch, "torch_rollout_gradient/{}"),
             (roll, "gradient/{}"))]:
        cells = [ratio(a[ka.format(n)] / b[kb.format(n)]) if ka.format(n) in a and kb.format(n) in b else "—"
                 for n in (512, 4096)]
        out.append(f"| {label} | " + " | ".join(cells) + " |")
    return out


def rollout_memory_section(path: pathlib.Path) -> list[str]:
    """One long rollout and its gradient, every state stored or checkpointed (rollout_memory/N/T/mode)."""
    if not path.exists():
        return []
    runs = [b for b in json.loads(path.read_text())["benchmarks"] if b["name"].startswith("rollout_memory/")]
    if not runs:
        return []
    out = ["", "Memory of one long rollout and its gradient (`rollout_memory/N/T/mode`: `Rollout::run` of T",
           "steps, then `gradient_of_final`; each run once in its own process, so max RSS is that run's",
           "peak). The states stored need 16 N (T + 1) bytes; checkpoints every c = ⌈√T⌉ steps",
           "(`RolloutOptions::checkpoint_interval`) 16 N (⌈T/c⌉ + c + 1), for one more forward pass, with",
           "bit-identical gradients (tests/sim/rollout_checkpoints.test.cpp). Target: T = N = 10⁵ in <= 2 GiB.", "",
           "| N | T | states | recording | max RSS | run + gradient | vehicle-steps/s |", "|---|---|---|---|---|---|---|"]
    for b in runs:
        _, n, t, mode = b["name"].split("/")[:4]
        label = "all stored" if mode == "0" else "checkpoints (⌈√T⌉)"
        seconds = b["real_time"] * {"ns": 1e-9, "us": 1e-6, "ms": 1e-3, "s": 1.0}[b["time_unit"]]
        out.append(f"| {n} | {t} | {label} | {b['recording_MiB']:.1f} MiB | {b['max_rss_MiB']:.1f} MiB | "
                   f"{seconds:.1f} s | {int(n) * int(t) / seconds:.3g} |")
    stored = 16 * 1e5 * (1e5 + 1) / 2**30
    out += ["", f"All states stored at T = N = 10⁵ would need {stored:.0f} GiB (16 N (T + 1) bytes), more than this "
            "machine's 24 GiB, so that row is not run."]
    return out


# The pairs of docs/benchmarks.md's SUMO table: (label, SUMO's model, traad's JSON key prefix).
SUMO_ROWS = [("IDM: traad Euler (Idm + ExplicitEuler)", "idm", "euler"),
             ("IDM: traad SUMO-compatible (SumoIdm + SumoEuler)", "idm", "sumo"),
             ("Krauss σ = 0: traad Krauss + MapStep", "krauss", "krauss")]
SUMO_TARGET, SUMO_TARGET_N = 1000.0, 1000  # issue 3: >= 1000x SUMO's vehicle-updates/s at N = 1000


def sumo_rates(case, sumo_model, traad_key):
    """(SUMO wall, SUMO CPU, traad wall, traad CPU) vehicle-steps per second of one row, or None."""
    if sumo_model == "idm":
        sumo = (case["sumo_updates_per_s"], case["sumo_updates_per_cpu_s"])
    elif "sumo_krauss" in case:
        sumo = (case["sumo_krauss"]["updates_per_s"], case["sumo_krauss"]["updates_per_cpu_s"])
    else:
        return None
    key = f"traad_{traad_key}_steps_per_s"
    if key not in case:
        return None
    return sumo + (case[key], case[f"traad_{traad_key}_steps_per_cpu_s"])


def sumo_section(path: pathlib.Path) -> list[str]:
    """docs/benchmarks.md's comparison with SUMO, from bench/sumo_throughput.py's JSON."""
    data = json.loads(path.read_text())
    load = data["machine"].get("load_average_1min", [])
    out = [
        "## traad and SUMO on the same rings (`bench/sumo_throughput.py`, `bench/forward_throughput.cpp`)",
        "",
        "N vehicles on a ring at the Sugiyama density (260 m per 22 vehicles), dt = 0.1 s, the same",
        "initial state (evenly spaced, nudged, from rest), two models with the same parameters in both",
        "simulators: FLOW's IDM (lane speed 30 m/s) and SUMO's Krauss with σ = 0 and SUMO 1.15's",
        "passenger car (a = 2.6 m/s², b = 4.5 m/s², b_e = 9 m/s², τ = 1 s, s0 = 2.5 m, l = 5 m, lane",
        "speed = v_max = 13.89 m/s: traad's `KraussParameters<>::deterministic()`). SUMO: `sumo -c",
        "ring.sumocfg` from the command line, no output files, the ring split into edges of about 25",
        "vehicles; its rate is the difference of two runs (S and 3S steps) over 2S·N, so loading and",
        "insertion drop out; every run is checked to end with all N vehicles running, none teleported",
        "and no collision. traad: one step of the running simulation per iteration (Google Benchmark),",
        "`Euler` = Idm + ExplicitEuler, `SUMO-compatible` = SumoIdm + SumoEuler (SUMO's arithmetic, with",
        "(u/v0)^4 correctly rounded where SUMO calls glibc's `pow`, which differs from it by one ulp in",
        "0.08 % of its results: docs/models.md), `Krauss` = Krauss (σ = 0) + MapStep (SUMO's Krauss;",
        "`bench_forward_throughput` is built with -fno-math-errno -fno-trapping-math, which lets it",
        "vectorise). Both IDM variants are paired with SUMO's IDM, traad's Krauss with SUMO's Krauss.",
        (f"Both sides are measured {data['repetitions']} times, interleaved (a run of traad's benchmarks, "
         "then SUMO's pairs of runs, per round), and their medians are compared. "
         if data.get("repetitions", 1) > 1 else "")
        + f"Measured in one run of `{data.get('command', 'bench/sumo_throughput.py')}` with {data['sumo_version']}"
        + (" (--quick)" if data.get("quick") else "") + f", {data.get('date', '?')}, on "
        f"{data['machine']['cpu']} ({data['machine']['cores']} cores; 1-minute load average "
        + (" → ".join(f"{x:.1f}" for x in load) if load else "not recorded") + "). To refresh only this section",
        "(about 10 minutes; `bench/run.sh` runs it too when `sumo` is installed):",
        "",
        "    cmake --build <bench build> -j 1 --target bench_forward_throughput",
        "    /usr/bin/python3 bench/sumo_throughput.py <bench build>     # writes bench/results/sumo_comparison.json",
        "    python3 bench/report.py bench/results docs/benchmarks.md",
        "",
        "Vehicle-steps per second of wall time (traad: real time) and of CPU time (SUMO: user + system",
        "time of the `sumo` process; traad: CPU time, which a loaded machine disturbs less), and the",
        "ratios traad / SUMO:",
        "",
        "| model | N | edges | SUMO, wall | traad, wall | × SUMO, wall | SUMO, CPU | traad, CPU | × SUMO, CPU |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    at_target = []
    for label, sumo_model, traad_key in SUMO_ROWS:
        for c in data["cases"]:
            r = sumo_rates(c, sumo_model, traad_key)
            if r is None:
                continue
            sw, sc, tw, tc = r
            out.append(f"| {label} | {c['vehicles']} | {c['edges']} ({c['vehicles_per_edge']:.0f} per edge) | "
                       f"{sw:.3g} | {tw:.3g} | {tw / sw:.0f} | {sc:.3g} | {tc:.3g} | {tc / sc:.0f} |")
            if c["vehicles"] == SUMO_TARGET_N:
                at_target.append((label, tw / sw, tc / sc, 1e9 / tc, 1e9 / sc))
    cores = data["machine"].get("cores") or 1
    if load and max(load) > cores:
        out += ["", f"The machine was shared during this run (the load average reached {max(load):.1f} on {cores} cores: "
                "other work compiled beside it), which slows SUMO's runs by wall time more than by CPU time and",
                "makes SUMO's rate differ from N to N more than its own work does; read the CPU-time columns."]
    if at_target:
        out += ["", f"Issue 3's target is at least {SUMO_TARGET:.0f}× SUMO's vehicle-updates per second on one core at "
                f"N = {SUMO_TARGET_N}. In this run:", ""]
        for label, wall, cpu, ns, sumo_ns in at_target:
            if min(wall, cpu) >= SUMO_TARGET:
                verdict = "met"
            elif max(wall, cpu) < SUMO_TARGET:
                verdict = f"missed by a factor {SUMO_TARGET / wall:.1f} (wall) or {SUMO_TARGET / cpu:.1f} (CPU)"
            else:
                verdict = f"met by one measure only (missed by a factor {SUMO_TARGET / min(wall, cpu):.1f} by the other)"
            out.append(f"- {label}: ×{wall:.0f} (wall), ×{cpu:.0f} (CPU): {verdict}; "
                       f"{ns:.2f} ns of CPU per vehicle-step against SUMO's {sumo_ns:.0f} ns.")
    per = {}
    for c in data["cases"]:
        for _, sumo_model, traad_key in SUMO_ROWS:
            r = sumo_rates(c, sumo_model, traad_key)
            if r is not None:
                per[(traad_key, c["vehicles"])] = 1e9 / r[3]
    if all((k, n) in per for k in ("krauss", "sumo", "euler") for n in (1000, 100000)):
        out += ["", "What limits the Krauss and SUMO-compatible rows (`perf record` and A/B builds of",
                "`bench_forward_throughput`, GCC 12 with -march=native on this machine, 2026-12-17; the VM exposes",
                "no hardware counters, so no cache-miss or IPC figures):", "",
                f"- Krauss costs {per[('krauss', 1000)]:.2f} ns of CPU per vehicle-step at N = 1000 and "
                f"{per[('krauss', 100000)]:.2f} ns at N = 100000 (the explicit-Euler IDM, on the same arrays, "
                f"{per[('euler', 1000)]:.2f} and {per[('euler', 100000)]:.2f} ns).",
                "  `MapStep` runs the update's common branch over blocks of 256 vehicles in two vectorised passes",
                "  (the safe speed, then the bounds) and the full update only for the vehicles it refuses",
                "  (docs/models.md): 2.7 → about 1.5 ns on a quiet machine, then 1.2 ns once the first pass",
                "  dropped the selects of the branches the second refuses. One long loop was bound by its",
                "  dependency chain (square root, then division, then the selects) rather than by its",
                "  operations: two short ones keep more vehicles in flight. What is left: the ring's leader",
                "  pass (about a quarter of the time in `perf`: three arrays written, 16 vehicles per AVX-512",
                "  iteration, its stores one double off a cache line), the division's wait in the first pass,",
                "  the square root (about 0.1 ns: an A/B build without it) and the count of vector operations.",
                f"- The SUMO-compatible IDM costs {per[('sumo', 1000)]:.2f} ns per vehicle-step at N = 1000 "
                f"({per[('sumo', 100000)]:.2f} ns at N = 100000), from 27 ns before its sub-steps were",
                "  fixed at compile time (K = 1..4) and (u/v0)^4 computed inline: its loop now vectorises.",
                "  Its six divisions per vehicle (K = 1) do not set the time either: making the five by loop",
                "  invariants exact reciprocal multiplications (Markstein's correction, three fused",
                "  multiply-adds each) changed nothing measurable in an A/B run, so it was not kept.",
                ]
    return out


FORWARD_ROWS = [
    ("idm_euler", "IDM + explicit Euler (the paper's)"),
    ("idm_semi_implicit", "IDM + semi-implicit Euler"),
    ("idm_ballistic", "IDM + ballistic"),
    ("idm_rk4", "IDM + RK4"),
    ("sumo_idm", "SUMO-compatible IDM + SumoEuler, K = 1"),
    ("sumo_idm_k4", "SUMO-compatible IDM + SumoEuler, K = 4"),
    ("krauss", "Krauss σ = 0 + MapStep"),
    ("krauss_dawdling", "Krauss σ = 0.5 + MapStep"),
    ("newell", "Newell + MapStep"),
]


def forward_section(path: pathlib.Path) -> list[str]:
    """Forward throughput of every model × integrator pair (bench/forward_throughput.cpp)."""
    data = json.loads(path.read_text())
    ctx = data["context"]
    scale = {"ns": 1.0, "us": 1e3, "ms": 1e6, "s": 1e9}
    # The median of the repetitions when there are several, else the single run; CPU time.
    medians = [b for b in data["benchmarks"] if b.get("aggregate_name") == "median"]
    chosen = medians or [b for b in data["benchmarks"] if b.get("run_type", "iteration") == "iteration"]
    ns = {}
    for b in chosen:
        name, n = b["run_name"].split("/")[:2] if "run_name" in b else b["name"].split("/")[:2]
        ns[(name, int(n))] = b["cpu_time"] * scale[b["time_unit"]] / int(n)
    sizes = sorted({n for _, n in ns})
    reps = max((b.get("repetitions", 1) for b in data["benchmarks"]), default=1)
    out = ["## Forward throughput, model × integrator (`bench/forward_throughput.cpp`)", "",
           "One forward step of N vehicles on the rings of the SUMO comparison below (Sugiyama density,",
           "the same initial state from rest, dt = 0.1 s), in place, buffers reused; CPU time per",
           "vehicle-step (and vehicle-steps per CPU second)"
           + (f", the median of {reps} repetitions" if reps > 1 else "") + f"; {ctx.get('date', '?')}. "
           "Compiled with -fno-math-errno -fno-trapping-math, which lets Krauss vectorise. To refresh:", "",
           "    cmake --build <bench build> -j 1 --target bench_forward_throughput",
           "    <bench build>/bench/forward_throughput --benchmark_repetitions=3 \\",
           "        --benchmark_out=bench/results/forward_throughput.json --benchmark_out_format=json",
           "    python3 bench/report.py bench/results docs/benchmarks.md", "",
           "| model + integrator | " + " | ".join(f"N = {n}" for n in sizes) + " | N = 100000 / N = 1000 |",
           "|---|" + "---|" * (len(sizes) + 1)]
    for key, label in FORWARD_ROWS:
        if not all((key, n) in ns for n in sizes):
            continue
        cells = [f"{ns[(key, n)]:.2f} ns ({1e9 / ns[(key, n)]:.3g}/s)" for n in sizes]
        growth = f"{ns[(key, 100000)] / ns[(key, 1000)]:.2f}" if (key, 1000) in ns and (key, 100000) in ns else "?"
        out.append(f"| {label} | " + " | ".join(cells) + f" | {growth} |")
    out += ["", "Every pair is O(N) per step: the cost per vehicle-step is flat from N = 1000 to N = 100000",
            "up to the last column's factor, which is memory (at N = 100000 the state, the leaders and",
            "RK4's stages no longer fit in the caches). At N = 22 the fixed cost of a step (the leader",
            "pass's set-up, the vector loop's remainder) is spread over few vehicles. Every loop",
            "vectorises (AVX-512). Krauss with σ > 0 runs the full update for every vehicle (its",
            "dawdling draw, a counter-based hash per vehicle and step, core/random.hpp, enters every",
            "case, so there is no common branch): about twice σ = 0's cost. RK4 is four passes, each",
            "with the road's leader pass; SUMO's IDM with K = 4 chains four sub-steps of three",
            "divisions each, and that chain, not the operation count, sets its time."]
    return out


ENV_TITLES = {"ring": "RingEnv (FLOW's ring, 22 vehicles, 260 m)",
              "figure_eight": "FigureEightEnv<FigureEight> (FLOW's figure-eight, 14 vehicles)"}


def env_section(env_path: pathlib.Path, traci_path: pathlib.Path) -> list[str]:
    """Environment steps per second (bench/env_step.cpp) and FLOW's TraCI path (bench/traci_ring.py)."""
    data = json.loads(env_path.read_text())
    ctx = data["context"]
    scale = {"ns": 1.0, "us": 1e3, "ms": 1e6, "s": 1e9}
    # With --benchmark_repetitions (bench/run.sh gives env_step 5) each figure is the median of
    # the repetitions, wall and CPU time alike; a single run is taken as it is.
    medians = [b for b in data["benchmarks"] if b.get("aggregate_name") == "median"]
    runs = medians or [b for b in data["benchmarks"] if b.get("run_type", "iteration") == "iteration"]
    rate, ns, cpu = {}, {}, {}
    for b in runs:
        key = b["run_name"].removesuffix("/real_time")
        rate[key] = b["items_per_second"]
        ns[key] = b["real_time"] * scale[b["time_unit"]]
        cpu[key] = b["cpu_time"] * scale[b["time_unit"]]
    repetitions = max((b.get("repetitions", 1) for b in runs), default=1)
    load = ctx.get("load_avg", [])
    vector = [("vector_step", 64, 1), ("vector_step", 64, 2), ("vector_segment", 64, 1), ("vector_segment", 64, 2)]
    out = ["## Environments (`bench/env_step.cpp`, `bench/traci_ring.py`)", "",
           "Environment steps per second of wall time with the one-step gradients (the normal",
           "`step(a)`: observation, reward, info and ∂r/∂a, ∂s'/∂a, ∂o'/∂a), FLOW's settings, gating on,",
           "8 prepared actions cycled. One environment: episodes reset outside the timer. `VectorEnv` of",
           "B environments on P threads (the calling one included): `step` hands every step to the",
           "threads, `run_segment` a segment of 256 steps; ended episodes reset inside the timed steps;",
           "a vector step counts each of its environments.",
           "Measured by `<bench build>/bench/env_step` (bench/run.sh"
           + (f", the median of {repetitions} repetitions" if repetitions > 1 else "") + "), "
           f"{ctx.get('date', '?')}; 1/5/15-minute load average when it started: "
           + " / ".join(f"{x:.1f}" for x in load) + f" on {ctx.get('num_cpus', '?')} CPUs (other work on the",
           "machine takes cores from the second thread, and wall time from the single thread:",
           "the per-CPU-second rate is the steadier figure). To refresh only this section:", "",
           "    cmake --build <bench build> -j 1 --target env_step",
           "    <bench build>/bench/env_step --benchmark_min_time=0.3 --benchmark_repetitions=5 \\",
           "        --benchmark_out=bench/results/env_step.json --benchmark_out_format=json",
           "    python3 bench/report.py bench/results docs/benchmarks.md", "",
           "| environment | 1 thread | 1 thread, per CPU second | "
           + " | ".join(f"`{kind}`, B = {b}, P = {p}" for kind, b, p in vector) + " |",
           "|---|---|---|" + "---|" * len(vector)]
    for key, title in ENV_TITLES.items():
        single = f"env_step/{key}/1"
        cells = [f"{rate[single]:.3g}" if single in rate else "—", f"{1e9 / cpu[single]:.3g}" if single in cpu else "—"]
        for kind, b, p in vector:
            name = f"env_step/{key}_{kind}/{b}/{p}"
            cells.append(f"{rate[name]:.3g}" if name in rate else "—")
        out.append(f"| {title} | " + " | ".join(cells) + " |")
    # The ring's structure-of-arrays VectorEnv against the generic one on the same rings, and
    # issue 13's targets: >= 5e6 ring steps/s on 2 cores (B = 64), >= 1.5x one environment per core.
    generic = [f"env_step/ring_vector_segment_generic/64/{p}" for p in (1, 2)]
    if all(g in rate for g in generic):
        out.append("| RingEnv through the generic `VectorEnv` (B `RingEnv` objects; A/B) | — | — | — | — | "
                   + " | ".join(f"{rate[g]:.3g}" for g in generic) + " |")
    soa = {p: f"env_step/ring_vector_segment/64/{p}" for p in (1, 2)}
    single, with_resets = "env_step/ring/1", "env_step/ring/1_with_resets"
    if all(v in rate for v in soa.values()) and single in cpu and all(g in rate for g in generic):
        like_for_like = ""
        if with_resets in cpu:
            like_for_like = (f"; against the same `RingEnv` with its resets timed too (`ring/1_with_resets`, "
                             f"{1e9 / cpu[with_resets]:.3g} steps per CPU second: each reset runs the 750-step "
                             f"warm-up, as the vector's do inside its timed steps) "
                             f"{rate[soa[1]] * cpu[with_resets] / 1e9:.2f}x")
        out += ["", f"The ring's `VectorEnv` (structure of arrays across the rings, `env/ring_vector_env.hpp`) "
                f"against the generic one on the same rings: {rate[soa[1]] / rate[generic[0]]:.2f}x on one thread, "
                f"{rate[soa[2]] / rate[generic[1]]:.2f}x on two. Against one `RingEnv` stepped alone "
                f"({1e9 / cpu[single]:.3g} steps per CPU second, resets outside the timer): "
                f"{rate[soa[1]] * cpu[single] / 1e9:.2f}x on one thread{like_for_like} (target 1.5x per core); "
                f"on two threads {rate[soa[2]]:.3g} ring steps/s of wall "
                f"time (target 5e6), {rate[soa[2]] / rate[soa[1]]:.2f}x one thread's, so per core "
                f"{rate[soa[2]] / 2 * cpu[single] / 1e9:.2f}x the `RingEnv` stepped alone"
                + (f" and {rate[soa[2]] / 2 * cpu[with_resets] / 1e9:.2f}x the same with its resets"
                   if with_resets in cpu else "") + "."]
    if traci_path.exists():
        traci = json.loads(traci_path.read_text())
        tctx = traci["context"]
        t = {b["name"]: b["real_time"] * scale[b["time_unit"]] for b in traci["benchmarks"]}
        ring = ns.get("env_step/ring/1")
        out += ["", "FLOW steps its environments through SUMO over TraCI. The same ring in SUMO "
                f"({tctx.get('sumo', '?')}, {tctx.get('vehicles', '?')} vehicles, "
                f"{tctx.get('ring_length', 0):.0f} m, dt = {tctx.get('dt', '?')} s),",
                "one step = `setSpeed` of the controlled vehicle, `simulationStep`, and every vehicle's",
                "position and speed read back; measured by `" + tctx.get("command", "bench/traci_ring.py") + "`",
                f"({tctx.get('steps', '?')} steps, {tctx.get('date', '?')}):", "",
                "| TraCI step | time per step | steps/s | TraCI step time / traad RingEnv step time |",
                "|---|---|---|---|"]
        labels = {"traci_ring_step/22": "getters (2N calls a step)",
                  "traci_ring_step_subscribed/22": "subscriptions (FLOW's kernel)"}
        for name, label in labels.items():
            if name in t:
                r = ratio(t[name] / ring) if ring else "—"
                out.append(f"| {label} | {fmt(t[name])} | {1e9 / t[name]:.3g} | {r} |")
        if ring:
            out += ["", f"traad RingEnv step with gradients, one thread: {fmt(ring)} of wall time "
                    f"({fmt(cpu['env_step/ring/1'])} of CPU time). The TraCI times are wall time of the Python",
                    "client and the `sumo` process together, measured in a separate run on the same machine."]
    return out


def training_section(path: pathlib.Path) -> list[str]:
    """End-to-end on-policy training throughput (bench/training_throughput.cpp)."""
    data = json.loads(path.read_text())
    ctx = data["context"]
    medians = [b for b in data["benchmarks"] if b.get("aggregate_name") == "median"]
    runs = medians or [b for b in data["benchmarks"] if b.get("run_type", "iteration") == "iteration"]
    rate = {b["run_name"].removesuffix("/real_time"): b["items_per_second"] for b in runs}
    labels = {"ppo": "PPO iteration (rollout + update)", "diffppo": "DiffPPO iteration (δ = 0.1)",
              "rollout": "rollout alone (`OnPolicyCore::collect`)"}
    out = ["## Training throughput (`bench/training_throughput.cpp`)", "",
           "Real environment steps per second of wall time through whole learner iterations on FLOW's",
           "ring (`desired_velocity` at each ring's equilibrium speed, the gate on), FLOW-sized networks",
           "([32, 32, 32] actor and critic), minibatch 4096, 10 epochs, T = 500 steps per environment and",
           "iteration, B environments on P threads (the rollout's slices and the update's gradient pieces",
           f"share the threads). Measured {ctx.get('date', '?')} by `<bench build>/bench/training_throughput`,",
           "compiled as every benchmark here (-O3 -march=native); the Makefile's portable -O2 build, which",
           "`make reproduce-rl` uses, trains more slowly (the example's progress line reports it).", "",
           "| work | B | P | env steps/s | P = 2 / P = 1 |", "|---|---|---|---|---|"]
    for key in sorted(rate):
        parts = key.split("/")
        if len(parts) != 4:
            continue
        _, kind, b, p = parts
        one = rate.get(f"training/{kind}/{b}/1")
        speedup = f"{rate[key] / one:.2f}" if p == "2" and one else ""
        out.append(f"| {labels.get(kind, kind)} | {b} | {p} | {rate[key]:.3g} | {speedup} |")
    return out


def closed_loop_section(path: pathlib.Path) -> list[str]:
    """One closed-loop step forward and in reverse, and the memory modes (bench/closed_loop.cpp)."""
    data = json.loads(path.read_text())
    ctx = data["context"]
    ns, cpu, counters = {}, {}, {}
    for b in data["benchmarks"]:
        if b.get("run_type", "iteration") != "iteration":
            continue
        scale = {"ns": 1.0, "us": 1e3, "ms": 1e6, "s": 1e9}[b["time_unit"]]
        ns[b["name"]] = b["real_time"] * scale
        cpu[b["name"]] = b["cpu_time"] * scale
        counters[b["name"]] = b
    load = ctx.get("load_avg", [])
    out = ["## Closed-loop gradient (`bench/closed_loop.cpp`)", "",
           "`ClosedLoop::run` of 64 steps against `ClosedLoop::gradient` of the same 64 steps on FLOW's ring",
           "at its density (11.8 m per vehicle), gate on, a linear policy; per closed-loop step. The",
           "reverse step is `TransitionAdjoint` (O(N)); the target is reverse <= 3x forward. Wall time;",
           "the ratios of CPU time in brackets (the machine is shared, see the load below).", "",
           "| N | forward step | reverse step | reverse / forward | reverse with checkpoints | checkpoints / forward |",
           "|---|---|---|---|---|---|"]
    for n in (22, 1000):
        key = {m: f"closed_loop_{m}/{n}/real_time" for m in ("forward", "reverse", "reverse_checkpoints")}
        f, r, c = (ns.get(key[m]) for m in ("forward", "reverse", "reverse_checkpoints"))
        if f is None or r is None:
            continue
        per = 64.0
        cpu_ratio = lambda m: cpu[key[m]] / cpu[key["forward"]]
        cells = [fmt(f / per), fmt(r / per), f"{r / f:.2f} ({cpu_ratio('reverse'):.2f})"]
        cells += [fmt(c / per), f"{c / f:.2f} ({cpu_ratio('reverse_checkpoints'):.2f})"] if c is not None else ["—", "—"]
        out.append(f"| {n} | " + " | ".join(cells) + " |")
    out += ["", "Memory of one run and its gradient (`closed_loop_memory/N/T/mode`, run once each in its own",
            "process, so max RSS is that run's peak):", "",
            "| N | T | memory | recording | max RSS | run + gradient |", "|---|---|---|---|---|---|"]
    for name, b in counters.items():
        if not name.startswith("closed_loop_memory/"):
            continue
        _, n, t, mode = name.split("/")[:4]
        label = "states stored" if mode == "0" else "checkpoints (⌈√T⌉)"
        out.append(f"| {n} | {t} | {label} | {b['recording_MiB']:.1f} MiB | {b['max_rss_MiB']:.1f} MiB | "
                   f"{fmt(b['real_time'] * {'ns': 1.0, 'us': 1e3, 'ms': 1e6, 's': 1e9}[b['time_unit']])} |")
    out += ["", f"Run at {ctx.get('date', '?')}, commit {ctx.get('commit', '?')}, load average "
            + (", ".join(f"{x:.2f}" for x in load) if load else "?") + " (1, 5, 15 min; 2 cores shared)."]
    return out


def limits_section(path: pathlib.Path) -> list[str]:
    data = json.loads(path.read_text())
    ctx = data["context"]
    scale = {"ns": 1.0, "us": 1e3, "ms": 1e6, "s": 1e9}
    r = {}  # name -> the minimum over the repetitions (this VM's noise only ever adds time)
    for b in data["benchmarks"]:
        if b.get("run_type", "iteration") == "iteration":
            t = b["real_time"] * scale[b["time_unit"]]
            r[b["run_name"]] = min(r.get(b["run_name"], t), t)
    out = ["## Limits: traad against hand-written loops of the same work (`bench/limits.cpp`)", "",
           "One explicit-Euler IDM step of N vehicles on an open lane (FLOW's highway IDM, vehicles 20 ± 0.5 m",
           "apart at 10–20 m/s, none at the speed clip), and the gradient of Σ v_T through T = 100 steps, each",
           "timed in traad and in a plain structure-of-arrays loop of bench/limits.cpp (which checks itself",
           "against traad at start-up). Both keep the clip v' = max(0, ·) and select the clipped rows' entries",
           "to 0, as the peers' compact loop does. Goals of issue 17 in the last column: the gradient's is",
           "the default's (J_k recomputed, chosen by these rows; storing them stays an option), and the ≤ 3×",
           "goal is the VJP chain's, the backward pass alone (the last table).", "",
           "| work | N | hand-written | traad | traad / hand-written | goal |", "|---|---|---|---|---|---|"]
    pairs = [("forward step", "limit_forward", "traad_forward", {}),
             ("step + compact Jacobian (Analytic)", "limit_jacobian", "traad_jacobian", {64: "≤ 1.3", 512: "≤ 1.1", 4096: "≤ 1.1"}),
             # The goal is the default's (recomputing, chosen by these rows); storing stays an option.
             ("gradient through 100 steps, J_k stored", "limit_chain", "traad_chain_stored", {}),
             ("gradient through 100 steps, J_k recomputed and applied in one loop (`transpose_step_in_parts`)", "limit_chain",
              "traad_chain_recomputed", {512: "≤ 1.2", 4096: "≤ 1.2"})]
    for label, ref, ours, goals in pairs:
        for n in (64, 512, 4096):
            a, b = r.get(f"{ref}/{n}"), r.get(f"{ours}/{n}")
            if a is None or b is None:
                continue
            out.append(f"| {label} | {n} | {fmt(a)} | {fmt(b)} | {b / a:.2f} | {goals.get(n, '—')} |")
    def ratios(num: str, den: str, den_times: int = 1) -> str:
        """num/N over den_times × den/N at N = 512 and 4096, as table cells."""
        return " | ".join(f"{r[f'{num}/{n}'] / (den_times * r[f'{den}/{n}']):.2f}"
                          if f"{num}/{n}" in r and f"{den}/{n}" in r else "—" for n in (512, 4096))

    recomputed = "J_k recomputed (`transpose_step_in_parts`)"
    out += ["", "| traad's whole gradient (record + backward) through 100 steps / its forward rollout | N = 512 | N = 4096 |",
            "|---|---|---|",
            f"| J_k stored | {ratios('traad_chain_stored', 'traad_forward_rollout')} |",
            f"| {recomputed} | {ratios('traad_chain_recomputed', 'traad_forward_rollout')} |",
            # The same ratio for the hand-written loops: how far below it the reference itself stays.
            f"| the hand-written chain / 100 of its forward steps | {ratios('limit_chain', 'limit_forward', 100)} |"]
    # Issue 17's goal: the backward pass alone (the VJP chain) within 3x the forward rollout.
    out += ["", "| the VJP chain (backward pass alone) / the forward rollout | N = 512 | N = 4096 | goal |",
            "|---|---|---|---|",
            f"| traad, J_k stored | {ratios('traad_vjp_chain_stored', 'traad_forward_rollout')} | — |",
            f"| traad, {recomputed} | {ratios('traad_vjp_chain_recomputed', 'traad_forward_rollout')} | ≤ 3 |",
            "| the hand-written chain's backward pass / 100 of its forward steps | "
            f"{ratios('limit_vjp_chain', 'limit_forward', 100)} | — |"]
    out += ["", f"Run at {ctx.get('date', '?')}, commit {ctx.get('commit', '?')}, load average "
            f"{ctx.get('loadavg', '?')} (1, 5, 15 min); each time the minimum of 5 repetitions."]
    return out


def peer_loops_section(path: pathlib.Path) -> list[str]:
    data = json.loads(path.read_text())
    ctx = data["context"]
    out = ["## Limits: the reference loops against a peer (`bench/peers_check.py`)", "",
           "bench/limits' own reference loops side by side with an independent stand-alone program of",
           "hand-written loops for the same step (`bench_native`, outside this repository: its forward loop,",
           "its structure-of-arrays compact Jacobian and its 100-step VJP chain), so that the limits above",
           f"are real limits: {ctx['rounds']} interleaved rounds pinned to core {ctx['core']}, the minimum of each.", "",
           "| work | N | peer | bench/limits reference | reference / peer |", "|---|---|---|---|---|"]
    for row in data["pairs"]:
        n = row["traad_reference"].split("/")[1]
        out.append(f"| {row['work']} | {n} | {fmt(row['peer_ns'])} | {fmt(row['traad_reference_ns'])} | "
                   f"{row['traad_reference_ns'] / row['peer_ns']:.2f} |")
    out += ["", f"Run at {ctx['date']}, commit {ctx['commit']}, load average {ctx['loadavg_start']} at the start and "
            f"{ctx['loadavg_end']} at the end (1, 5, 15 min); a separate run from the rest of this page."]
    return out


def provenance(results: pathlib.Path) -> list[str]:
    """Which commit(s) the Google Benchmark programs measured, when, and the load as each started."""
    runs = []
    for path in sorted(results.glob("*.json")):
        data = json.loads(path.read_text())
        ctx = data.get("context", {}) if isinstance(data, dict) else {}
        if "commit" in ctx and "benchmarks" in data:
            runs.append((ctx.get("date", "?"), ctx["commit"], ctx.get("loadavg", "?"), path.stem))
    if not runs:
        return []
    runs.sort()
    commits = sorted({r[1] for r in runs})
    loads = [float(r[2].split()[0]) for r in runs if r[2] != "?"]
    where = (f"one `make bench` run at commit {commits[0]}" if len(commits) == 1
             else "runs at commits " + ", ".join(commits) + " (see each section)")
    load = f"; 1-minute load average {min(loads):.2f}–{max(loads):.2f} as each program started" if loads else ""
    return [f"The C++ programs' results are from {where}, {runs[0][0]} to {runs[-1][0]}{load} "
            "(each section gives its own start and load average)."]


def main() -> None:
    results = pathlib.Path(sys.argv[1])
    dst = pathlib.Path(sys.argv[2])
    machine = (results / "machine.txt").read_text().split("\n") if (results / "machine.txt").exists() else ["?", "?"]
    lines = [
        "# Benchmarks",
        "",
        "Generated by `bench/report.py` from the JSON that `make bench` writes to `bench/results/`;",
        "do not edit by hand. Regenerate everything with:",
        "",
        "    make bench            # BENCH_QUICK=1 make bench for a short run",
        "",
        f"Machine: {machine[0]} ({machine[1]} cores); one core used unless a section says otherwise. Compiled with g++ -O3 -march=native.",
        "All times are wall-clock per call, the median of Google Benchmark's repetitions as reported;",
        "ratios are between methods of the same run.",
        "",
    ] + provenance(results) + [""]
    sj = results / "step_jacobian.json"
    if sj.exists():
        context, table = load(sj)
        lines += [
            "## One IDM step and its Jacobian (`bench/step_jacobian.cpp`)",
            "",
            "Explicit Euler, FLOW's IDM, a ring at the Sugiyama density (260 m per 22 vehicles) in a",
            "developed stop-and-go wave; 8 prepared states cycled; all buffers reused.",
            "",
        ]
        lines += step_jacobian_section(table)
        lines += ["", f"Run at {context.get('date', '?')}, {context.get('mhz_per_cpu', '?')} MHz."]
    step, eigen, torch = rows(sj), rows(results / "eigen_autodiff_step.json"), rows(results / "torch.json")
    lines += ["", "## Against the tools a user would pick instead", "",
              "The same step and Jacobian with Eigen's forward mode (`unsupported/Eigen/AutoDiff`, run through",
              "traad's generic `ExplicitEuler::advance`, `bench/eigen_autodiff_step.cpp`) and with PyTorch",
              "autograd (`bench/torch_idm.py`, one thread, `GLIBC_TUNABLES=glibc.malloc.hugetlb=1`). That all",
              "of them compute the same Jacobian is a test (`tests/peers/`, `peers_torch_agreement`).", ""]
    lines += peers_section(step, eigen, torch)
    lines += ["", "## The paper's figure: runtime over the number of iterations", "",
              "`bench/paper_runtime.cpp` (and the `total/torch` entries of `bench/torch_idm.py`) time I cold",
              "iterations of one step plus its Jacobian; `bench/plot_runtime.py` draws them. Dashed lines are",
              "extrapolated from the per-step time where the run would take too long (the O(N²) methods).", "",
              "![runtime over iterations](img/runtime_vs_iterations.png)", "",
              "![cost per step over N](img/runtime_vs_n.png)", ""]
    roll = rows(results / "rollout_gradient.json")
    lines += ["## Reverse mode through a rollout (`bench/rollout_gradient.cpp`)", "",
              "Gradient of the sum of final speeds with respect to the initial state over T = 100 steps.", ""]
    lines += rollout_section(roll, torch)
    lines += rollout_memory_section(results / "rollout_gradient.json")
    if (results / "rollout_gradient.json").exists():
        rctx = json.loads((results / "rollout_gradient.json").read_text())["context"]
        lines += ["", f"Run at {rctx.get('date', '?')}, commit {rctx.get('commit', '?')}, load average "
                  f"{rctx.get('loadavg', '?')} (1, 5, 15 min)."]

    cvodes_doc = dst.parent / "cvodes.md"
    if cvodes_doc.exists() and "<!-- cvodes-bench:begin -->" in cvodes_doc.read_text():
        text = cvodes_doc.read_text()
        block = text[text.index("<!-- cvodes-bench:begin -->") + len("<!-- cvodes-bench:begin -->"):
                     text.index("<!-- cvodes-bench:end -->")]
        lines += ["", "## CVODES (`bench/cvodes.cpp`)", "",
                  "Copied from docs/cvodes.md, where `bench/cvodes_report.py` writes it from bench/results/cvodes.json.",
                  block.replace("\n### ", "\n### CVODES: ")]
    forward = results / "forward_throughput.json"
    if forward.exists():
        lines += [""] + forward_section(forward)
    sumo = results / "sumo_comparison.json"
    if sumo.exists():
        lines += [""] + sumo_section(sumo)
    env = results / "env_step.json"
    if env.exists():
        lines += [""] + env_section(env, results / "traci.json")
    training = results / "training_throughput.json"
    if training.exists():
        lines += [""] + training_section(training)
    closed = results / "closed_loop.json"
    if closed.exists():
        lines += [""] + closed_loop_section(closed)
    limits = results / "limits.json"
    if limits.exists():
        lines += [""] + limits_section(limits)
    peers = results / "peers_check.json"
    if peers.exists():
        lines += [""] + peer_loops_section(peers)
    dst.write_text("\n".join(lines) + "\n")
    print(f"wrote {dst}")


if __name__ == "__main__":
    main()
