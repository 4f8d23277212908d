#!/usr/bin/env python3
"""Renders the CVODES benchmark (bench/cvodes.cpp) into docs/cvodes.md.

Usage: python3 bench/cvodes_report.py <cvodes.json> <docs/cvodes.md>

Replaces the text between `<!-- cvodes-bench:begin -->` and `<!-- cvodes-bench:end -->` in the
markdown file with tables read from the Google Benchmark JSON, so that every number there comes
from one run. Times are CPU time per call (the machine is shared; wall time is noisier).
"""
import json
import pathlib
import re
import sys

BEGIN, END = "<!-- cvodes-bench:begin -->", "<!-- cvodes-bench:end -->"
SCALE = {"ns": 1e-6, "us": 1e-3, "ms": 1.0, "s": 1e3}  # to milliseconds


def load(path: pathlib.Path):
    data = json.loads(path.read_text())
    rows = {}
    for b in data["benchmarks"]:
        if b.get("run_type", "iteration") != "iteration":
            continue
        rows[b["name"]] = {
            "ms": b["cpu_time"] * SCALE[b["time_unit"]],
            "steps": b.get("steps"),
            "rate": b.get("items_per_second"),
            "rel_err": b.get("rel_err"),
        }
    return data["context"], rows


def ms(x: float) -> str:
    return f"{x:.3g} ms" if x < 1000 else f"{x / 1000:.3g} s"


def forward_table(rows) -> list[str]:
    methods = [("forward_band", "BDF, band (folded ring)"), ("forward_klu", "BDF, KLU"),
               ("forward_gmres", "BDF, GMRES (JVP)"), ("forward_adams", "Adams, fixed point")]
    sizes = sorted({int(name.split("/")[1]) for name in rows if name.startswith("forward_") and "/" in name
                    and not name.startswith("forward_sensitivities")})
    out = ["| method | " + " | ".join(f"N = {n}" for n in sizes) + " | steps | vehicle-steps/s at the largest N |",
           "|---|" + "---|" * (len(sizes) + 2)]
    for key, title in methods:
        cells = [ms(rows[f"{key}/{n}"]["ms"]) if f"{key}/{n}" in rows else "—" for n in sizes]
        last = rows.get(f"{key}/{sizes[-1]}")
        steps = int(last["steps"]) if last else 0
        rate = f"{last['rate'] / 1e6:.2f}·10⁶" if last else "—"
        out.append(f"| {title} | " + " | ".join(cells) + f" | {steps} | {rate} |")
    band = {n: rows[f"forward_band/{n}"]["ms"] for n in sizes if f"forward_band/{n}" in rows}
    if len(band) >= 2:
        a, b = min(band), max(band)
        out += ["", f"Band, N = {a} → {b} (×{b // a} vehicles): CPU time ×{band[b] / band[a]:.0f} "
                f"({band[b] / b * 1e3 / rows[f'forward_band/{b}']['steps']:.2f} µs per vehicle and step at N = {b})."]
    return out


def lane_table(rows) -> list[str]:
    sizes = sorted({int(name.split("/")[1]) for name in rows if name.startswith("lane_")})
    out = ["| open lane, BDF | " + " | ".join(f"N = {n}" for n in sizes) + " | steps at the largest N |",
           "|---|" + "---|" * (len(sizes) + 1)]
    for key, title in [("lane_band", "band"), ("lane_klu", "KLU"), ("lane_gmres", "GMRES (JVP)")]:
        cells = [ms(rows[f"{key}/{n}"]["ms"]) if f"{key}/{n}" in rows else "—" for n in sizes]
        last = rows.get(f"{key}/{sizes[-1]}")
        out.append(f"| {title} | " + " | ".join(cells) + f" | {int(last['steps']) if last else '—'} |")
    return out


def gradient_table(rows) -> list[str]:
    sizes = sorted({int(name.split("/")[1]) for name in rows if name.startswith("adjoint/")})
    methods = [("forward_sensitivities/{n}", "forward sensitivities (7 parameters), rtol 1e-6"),
               ("adjoint/{n}/6", "adjoint (7 parameters + 2N initial state), rtol 1e-6"),
               ("adjoint/{n}/8", "adjoint, rtol 1e-8"),
               ("adjoint/{n}/10", "adjoint, rtol 1e-10"),
               ("euler_rollout/{n}/100", "explicit Euler Rollout (chained VJPs), dt = 0.1 s (paper)"),
               ("euler_rollout/{n}/10", "explicit Euler Rollout, dt = 0.01 s")]
    out = ["| gradient of the time-averaged mean speed: CPU time (error) | " + " | ".join(f"N = {n}" for n in sizes)
           + " |", "|---|" + "---|" * len(sizes)]
    for pattern, title in methods:
        cells = []
        for n in sizes:
            r = rows.get(pattern.format(n=n))
            cells.append(f"{ms(r['ms'])} ({r['rel_err']:.1e})" if r and r["rel_err"] is not None else "—")
        out.append(f"| {title} | " + " | ".join(cells) + " |")
    return out


def parameter_table(rows) -> list[str]:
    counts = sorted(int(name.split("/")[1]) for name in rows if name.startswith("parameters_forward/"))
    out = ["| N = 22, per-vehicle parameters | " + " | ".join(f"P = {p}" for p in counts) + " |",
           "|---|" + "---|" * len(counts)]
    out.append("| forward sensitivities along P directions | "
               + " | ".join(ms(rows[f"parameters_forward/{p}"]["ms"]) for p in counts) + " |")
    if "parameters_adjoint" in rows:
        out.append("| adjoint: all 7N = 154 and the state in one solve | "
                   + " | ".join(ms(rows["parameters_adjoint"]["ms"]) for _ in counts) + " |")
    return out


def main() -> None:
    src, dst = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2])
    context, rows = load(src)
    block = [BEGIN, "",
             f"Measured by `bench/cvodes.cpp` ({context.get('date', '?')}, {context.get('num_cpus', '?')} × "
             f"{context.get('mhz_per_cpu', '?')} MHz, g++ -O3 -march=native); regenerate with",
             "",
             "    cmake -S . -B build-bench -G Ninja -DCMAKE_BUILD_TYPE=Release -DTRAAD_BUILD_BENCHMARKS=ON \\",
             "          -DTRAAD_NATIVE=ON -DTRAAD_BUILD_TESTS=OFF -DTRAAD_BUILD_EXAMPLES=OFF",
             "    cmake --build build-bench -j1 --target bench_cvodes",
             "    build-bench/bench/cvodes --benchmark_out=bench/results/cvodes.json --benchmark_out_format=json",
             "    python3 bench/cvodes_report.py bench/results/cvodes.json docs/cvodes.md",
             "",
             "Ring at the Sugiyama density, 60 s from a perturbed equilibrium, CPU time per call.",
             "", "### Forward solve", ""]
    block += forward_table(rows)
    block += ["", "Open lane: a platoon 11 m apart at 10 m/s behind a leader braking to 4 m/s at 20 s and "
              "speeding up to 12 m/s at 30 s.", ""]
    block += lane_table(rows)
    block += ["", "### Gradients", "",
              "Error: max over θ of |g − g_ref| / max |g_ref| against the adjoint at rtol = atol = 1e-11. "
              "The Euler rows differentiate the discrete scheme exactly; their error is the scheme's "
              "O(dt) distance from the ODE.", ""]
    block += gradient_table(rows)
    block += ["", "### Many parameters", ""]
    block += parameter_table(rows)
    block += ["", END]
    text = dst.read_text()
    pattern = re.compile(re.escape(BEGIN) + ".*?" + re.escape(END), re.S)
    if not pattern.search(text):
        sys.exit(f"{dst}: no {BEGIN} … {END} block to replace")
    dst.write_text(pattern.sub(lambda _: "\n".join(block), text))
    print(f"wrote the benchmark tables into {dst}")


if __name__ == "__main__":
    main()
