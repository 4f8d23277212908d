#!/usr/bin/env python3
"""traad's forward throughput against SUMO's on identical ring scenarios, measured in one run.

Usage: bench/sumo_throughput.py <bench build dir> [--out bench/results/sumo_comparison.json]
                                [--min-time S] [--quick] [--sizes N ...]

For N in {22, 1000, 100000} vehicles on a ring at the Sugiyama density (260 m per 22 vehicles),
dt = 0.1 s, from the same initial state (evenly spaced, nudged, from rest), with two models:
FLOW's IDM (lane speed 30 m/s) and SUMO's Krauss with sigma = 0 and its passenger-car values
(traad's KraussParameters defaults; lane speed = vmax = 13.89 m/s, as in tests/sumo/sumo_ring.py):

- traad: <build>/bench/forward_throughput (Google Benchmark), vehicle-steps per second of
  `idm_euler` (Idm + ExplicitEuler), `sumo_idm` (SumoIdm + SumoEuler, SUMO's arithmetic) and `krauss`
  (Krauss sigma = 0 + MapStep, SUMO's Krauss);
- SUMO: the wall time (and the CPU time) of `sumo -c ring.sumocfg` from the command line with no output files,
  the ring split into edges of about 25 vehicles each (at least 3), every vehicle routed a few
  edges beyond the distance it can cover; carFollowModel="IDM", and carFollowModel="Krauss"
  sigma="0". SUMO runs twice per model and N, for S and 3S steps; the difference of the two wall
  times over 2S·N is its vehicle-updates per second with loading and insertion taken out (the
  total-time rate is reported too). Both sides are repeated (--repetitions, default 5), interleaved
(traad's benchmarks, then SUMO's pairs of runs, five times), and their medians compared. Every run must end with all N vehicles running, none
  teleported and no collision (SUMO's --duration-log.statistics), or the script stops.

The ratio traad/SUMO divides the two rates, by wall time (traad: Google Benchmark's real time)
and by CPU time; the IDM rows pair SUMO's IDM with traad's `idm_euler` and `sumo_idm`, the Krauss rows
SUMO's Krauss with traad's `krauss`. Everything goes to one JSON file, which bench/report.py turns into a section of
docs/benchmarks.md.
"""
import argparse
import json
import math
import os
import pathlib
import platform
import re
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

HERE = pathlib.Path(__file__).resolve().parent
SIZES = [22, 1000, 100000]
DT = 0.1
# Per model: SUMO's vType (the same values as traad's parameters in bench/forward_throughput.cpp) and
# the lane speed. IDM: FLOW's highway values (IdmParameters::flow_highway(), SumoIdm's defaults).
# Krauss: SUMO 1.15's passenger car (KraussParameters<>::deterministic(), include/traad/models/
# krauss.hpp), the lane speed equal to its vmax as in tests/sumo/sumo_ring.py.
MODELS = {
    "idm": dict(lane_speed=30.0, vtype='<vType id="car" carFollowModel="IDM" accel="1" decel="1.5" '
                'emergencyDecel="9" tau="1" minGap="2" length="5" maxSpeed="55.55" delta="4" speedFactor="1" '
                'speedDev="0" sigma="0"/>'),
    "krauss": dict(lane_speed=13.89, vtype='<vType id="car" carFollowModel="Krauss" accel="2.6" decel="4.5" '
                   'emergencyDecel="9" apparentDecel="4.5" tau="1" minGap="2.5" length="5" maxSpeed="13.89" '
                   'speedFactor="1" speedDev="0" sigma="0"/>'),
}
# SUMO steps S per size (it runs S and 3S): about 10^6 (N = 1000: 3·10^6, N = 100000: 4·10^6)
# vehicle-updates in the difference, well above the noise of loading the network and inserting the
# vehicles.
SUMO_STEPS = {22: 20000, 1000: 1500, 100000: 20}
QUICK_STEPS = {22: 2000, 1000: 50, 100000: 5}
# The pairs of bench/forward_throughput.cpp that run against SUMO: FLOW's IDM with the paper's
# explicit Euler and with SUMO's arithmetic (both against SUMO's IDM), Krauss with sigma = 0.
TRAAD_PAIRS = ["idm_euler", "sumo_idm", "krauss"]


def initial_state(n, length):
    """bench/forward_throughput.cpp's state: evenly spaced, nudged, rounded to 1e-2 m, at rest."""
    xs = [round(((n - 1 - i) * length / n + 0.8 * math.sin(1.3 * i)) % length * 100.0) / 100.0 for i in range(n)]
    front = max(range(n), key=lambda i: xs[i])
    return [xs[(front + i) % n] for i in range(n)]


def sumo_env():
    env = dict(os.environ)
    if "SUMO_HOME" not in env and pathlib.Path("/usr/share/sumo").is_dir():
        env["SUMO_HOME"] = "/usr/share/sumo"
    return env


def check(cmd, cwd):
    out = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, env=sumo_env())
    if out.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({out.returncode}): {out.stderr[-2000:]}")
    return out


def write_ring(work, n, steps, model):
    length = 260.0 / 22.0 * n
    edges = max(3, round(n / 25))  # 2 edges between 2 nodes would be a U-turn pair
    speed = MODELS[model]["lane_speed"]
    radius = length / (2.0 * math.pi)
    seg = round(length / edges, 2)  # netconvert keeps 2 decimals; declare what it will write
    nodes = ["<nodes>"] + [
        f'  <node id="n{k}" x="{radius * math.cos(2 * math.pi * k / edges):.4f}" '
        f'y="{radius * math.sin(2 * math.pi * k / edges):.4f}" type="priority"/>' for k in range(edges)] + ["</nodes>"]
    (work / "ring.nod.xml").write_text("\n".join(nodes) + "\n")
    xml_edges = ["<edges>"] + [
        f'  <edge id="e{k}" from="n{k}" to="n{(k + 1) % edges}" numLanes="1" speed="{speed}" length="{seg:.2f}"/>'
        for k in range(edges)] + ["</edges>"]
    (work / "ring.edg.xml").write_text("\n".join(xml_edges) + "\n")
    check([shutil.which("netconvert"), "--node-files", "ring.nod.xml", "--edge-files", "ring.edg.xml",
           "--no-internal-links", "true", "--no-turnarounds", "true", "--output-file", "ring.net.xml"], work)
    ring = seg * edges
    ahead = math.ceil(speed * steps * DT / seg) + 3  # edges a vehicle could reach, plus a margin
    rows = ['<routes>', "  " + MODELS[model]["vtype"]]
    for i, x in enumerate(initial_state(n, ring)):
        k = min(int(x // seg), edges - 1)
        route = " ".join(f"e{(k + j) % edges}" for j in range(ahead))
        rows.append(f'  <vehicle id="v{i}" type="car" depart="0" departPos="{x - k * seg:.2f}" departSpeed="0">'
                    f'<route edges="{route}"/></vehicle>')
    rows.append("</routes>")
    (work / "ring.rou.xml").write_text("\n".join(rows) + "\n")
    (work / "ring.sumocfg").write_text(f"""<configuration>
  <input><net-file value="ring.net.xml"/><route-files value="ring.rou.xml"/></input>
  <time><begin value="0"/><end value="{(steps + 1) * DT!r}"/><step-length value="{DT!r}"/></time>
  <processing><time-to-teleport value="-1"/></processing>
  <report><no-step-log value="true"/><no-warnings value="true"/><duration-log.statistics value="true"/></report>
</configuration>
""")
    return edges


def statistic(out, pattern):
    """An integer from SUMO's --duration-log.statistics summary (0 when the line is absent)."""
    found = re.search(pattern, out)
    return int(found.group(1)) if found else 0


def sumo_times(n, steps, tmp, model):
    """Wall time and CPU time (user + sys) of one `sumo` run, s; and the number of edges. Raises
    unless all n vehicles were inserted and still run at the end, with no teleport or collision."""
    work = pathlib.Path(tmp) / f"{model}_n{n}_s{steps}"
    work.mkdir(parents=True, exist_ok=True)
    edges = write_ring(work, n, steps, model)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    out = check([shutil.which("sumo"), "-c", "ring.sumocfg"], work).stdout
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    counts = {key: statistic(out, pattern) for key, pattern in [
        ("inserted", r"Inserted: (\d+)"), ("running", r"Running: (\d+)"),
        ("teleports", r"Teleports: (\d+)"), ("collisions", r"Collisions: (\d+)")]}
    if counts != {"inserted": n, "running": n, "teleports": 0, "collisions": 0}:
        raise RuntimeError(f"SUMO {model}, N = {n}, {steps} steps: not the intended work ({counts}):\n{out}")
    return wall, cpu, edges


def sumo_pair(n, s, tmp, model):
    """One pair of SUMO runs, s and 3s steps: wall and CPU times, the number of edges, and the
    vehicle-updates per second of their difference (wall and CPU) and of the longer run."""
    w1, c1, edges = sumo_times(n, s, tmp, model)
    w3, c3, _ = sumo_times(n, 3 * s, tmp, model)
    return edges, {"wall_s": [w1, w3], "cpu_s": [c1, c3],
                   "updates_per_s": n * 2 * s / (w3 - w1) if w3 > w1 else float("nan"),
                   "updates_per_cpu_s": n * 2 * s / (c3 - c1) if c3 > c1 else float("nan"),
                   "updates_per_s_including_load": n * 3 * s / w3}


def sumo_rate(pairs, s):
    """SUMO's rates from its pairs of runs: the medians, with each pair's rate listed."""
    median = lambda key: statistics.median(p[key] for p in pairs)
    return {"steps": [s, 3 * s], "repetitions": len(pairs),
            "wall_s": pairs[0]["wall_s"], "cpu_s": pairs[0]["cpu_s"],
            "updates_per_s": median("updates_per_s"), "updates_per_cpu_s": median("updates_per_cpu_s"),
            "updates_per_s_including_load": median("updates_per_s_including_load"),
            "updates_per_s_runs": [p["updates_per_s"] for p in pairs],
            "updates_per_cpu_s_runs": [p["updates_per_cpu_s"] for p in pairs]}


def traad_rates(build, min_time, tmp):
    """traad's vehicle-steps per second (wall, CPU) per (benchmark, N), one run of every benchmark."""
    exe = pathlib.Path(build) / "bench" / "forward_throughput"
    if not exe.exists():
        raise RuntimeError(f"{exe} not found: build the benchmarks first (make bench)")
    out = pathlib.Path(tmp) / "traad.json"
    subprocess.run([str(exe), f"--benchmark_min_time={min_time}", f"--benchmark_out={out}",
                    f"--benchmark_filter=^({'|'.join(TRAAD_PAIRS)})/", "--benchmark_out_format=json"],
                   check=True, stdout=subprocess.DEVNULL)
    data = json.loads(out.read_text())
    rates = {}
    for b in data["benchmarks"]:
        name, n = b["name"].split("/")[:2]
        scale = {"ns": 1e-9, "us": 1e-6, "ms": 1e-3, "s": 1.0}[b["time_unit"]]
        # vehicle-steps per second of wall time and of CPU time
        rates[(name, int(n))] = (int(n) / (b["real_time"] * scale), int(n) / (b["cpu_time"] * scale))
    return rates, data["context"]


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("build")
    ap.add_argument("--out", default=str(HERE / "results" / "sumo_comparison.json"))
    ap.add_argument("--min-time", type=float, default=0.5)
    ap.add_argument("--quick", action="store_true", help="fewer SUMO steps and a short traad run")
    ap.add_argument("--sizes", type=int, nargs="+", choices=SIZES, default=SIZES, help="a subset of N (checks)")
    ap.add_argument("--repetitions", type=int, default=5,
                    help="rounds of traad's benchmarks and SUMO's pairs of runs; the medians are compared")
    args = ap.parse_args()
    if shutil.which("sumo") is None or shutil.which("netconvert") is None:
        print("sumo_throughput: sumo and netconvert are needed (scripts/install-deps.sh --sumo)")
        return 1
    steps_for = QUICK_STEPS if args.quick else SUMO_STEPS
    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp:
        repetitions = 1 if args.quick else max(1, args.repetitions)
        # The repetitions interleave the two simulators (traad's benchmarks, then SUMO's pairs of
        # runs for every N and model), so both sample the same stretches of a shared machine.
        traad_runs, pairs, edges_of, context = [], {}, {}, {}
        for _ in range(repetitions):
            rates_r, context = traad_rates(args.build, 0.05 if args.quick else args.min_time, tmp)
            traad_runs.append(rates_r)
            for n in args.sizes:
                for model in MODELS:
                    edges_of[n], pair = sumo_pair(n, steps_for[n], tmp, model)
                    pairs.setdefault((n, model), []).append(pair)
        rates = {key: tuple(statistics.median(run[key][k] for run in traad_runs) for k in (0, 1))
                 for key in traad_runs[0]}
        version = check([shutil.which("sumo"), "--version"], tmp).stdout.splitlines()[0]
        cases = []
        for n in args.sizes:
            s = steps_for[n]
            edges = edges_of[n]
            idm, krauss = sumo_rate(pairs[(n, "idm")], s), sumo_rate(pairs[(n, "krauss")], s)
            sumo_wall, sumo_cpu = idm["updates_per_s"], idm["updates_per_cpu_s"]
            euler, compat, ours = rates[("idm_euler", n)], rates[("sumo_idm", n)], rates[("krauss", n)]
            case = {
                "vehicles": n, "edges": edges, "vehicles_per_edge": n / edges,
                "sumo_steps": idm["steps"], "sumo_wall_s": idm["wall_s"], "sumo_cpu_s": idm["cpu_s"],
                "sumo_updates_per_s": sumo_wall, "sumo_updates_per_cpu_s": sumo_cpu,
                "sumo_updates_per_s_including_load": idm["updates_per_s_including_load"],
                "traad_euler_steps_per_s": euler[0], "traad_euler_steps_per_cpu_s": euler[1],
                "traad_sumo_steps_per_s": compat[0], "traad_sumo_steps_per_cpu_s": compat[1],
                "ratio_euler": euler[0] / sumo_wall, "ratio_sumo": compat[0] / sumo_wall,
                "ratio_euler_cpu": euler[1] / sumo_cpu, "ratio_sumo_cpu": compat[1] / sumo_cpu,
                # SUMO's Krauss (sigma = 0) against traad's Krauss + MapStep
                "sumo_krauss": krauss,
                "traad_krauss_steps_per_s": ours[0], "traad_krauss_steps_per_cpu_s": ours[1],
                "ratio_krauss": ours[0] / krauss["updates_per_s"],
                "ratio_krauss_cpu": ours[1] / krauss["updates_per_cpu_s"],
            }
            cases.append(case)
            print(f"N = {n}: SUMO IDM {sumo_wall:.3g} updates/s ({edges} edges), traad euler {euler[0]:.3g} "
                  f"(x{case['ratio_euler']:.0f}), sumo-compatible {compat[0]:.3g} (x{case['ratio_sumo']:.0f}); "
                  f"SUMO Krauss {krauss['updates_per_s']:.3g}, traad krauss {ours[0]:.3g} "
                  f"(x{case['ratio_krauss']:.0f}; CPU x{case['ratio_krauss_cpu']:.0f})", flush=True)
    cpu = "?"
    if pathlib.Path("/proc/cpuinfo").exists():
        for line in pathlib.Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    result = {"machine": {"cpu": cpu, "cores": os.cpu_count(), "platform": platform.platform(),
                          "load_average_1min": [load_before[0], os.getloadavg()[0]]},
              "traad_load_avg": context.get("load_avg", []),
              "command": "bench/sumo_throughput.py " + " ".join(sys.argv[1:]),
              "sumo_version": version, "date": context.get("date"), "quick": args.quick,
              "dt": DT, "repetitions": repetitions, "cases": cases}
    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
