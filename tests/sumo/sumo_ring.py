#!/usr/bin/env python3
"""The same single-lane ring in SUMO and in traad (traad-sim), from the same initial state, with
SUMO's IDM (traad-sim integrator = sumo) or SUMO's Krauss (model = krauss, the map step).
With σ = 0 it compares every vehicle's position and speed at every step; with Krauss σ > 0
(`--sigma S --replicas R`) the two simulators draw different random numbers, so it compares the
distribution of speeds instead: over R seeds each, the time-averaged mean and standard deviation
of the vehicles' speeds after a warm-up.

Usage:
  sumo_ring.py --traad-sim PATH [--model idm|krauss] [--stepping S] [--steps N] [--vehicles N]
               [--length M] [--edges E] [--speed V] [--tolerance T] [--work DIR] [--json FILE]
               [--series FILE]
  sumo_ring.py --traad-sim PATH --model krauss --sigma S [--replicas R] [--warmup SECONDS]
               [--relative-tolerance F] ...

Exit status: 0 agreement within the tolerance, 1 disagreement or a failed run, 77 when `sumo`
or `netconvert` is not installed (CTest's SKIP_RETURN_CODE; `make test` installs them), or 1
then if the environment sets TRAAD_REQUIRE_SUMO=1 (as .ci/run does). `--golden FILE` also
writes SUMO's trace of a sigma = 0 case for tests/sumo_golden/, which replays it without SUMO.

The SUMO scenario is generated here: a ring of E straight-drawn edges of equal declared length
(nodes on a circle, `--no-internal-links`, so vehicles pass from edge to edge with no junction
lane), one vehicle type (carFollowModel="IDM" with FLOW's parameters, or carFollowModel="Krauss"
with SUMO's passenger-car values; speedFactor 1, speedDev 0, the lane speed equal to the
model's speed limit), every vehicle departing at t = 0 with its position and speed given
(insertionChecks="none", so a moving start is inserted as given) and a route of enough laps;
`sumo --step-length dt --precision 8 --fcd-output`. netconvert rounds lane lengths to 1e-2 m;
the ring traad simulates is the sum of the lane lengths it wrote. Positions are rebuilt from
FCD's lane and lane position as unwrapped arc length, traad's convention.
"""
import argparse
import json
import math
import os
import pathlib
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET

SKIP = 77

# FLOW's IDM, in SUMO's vType vocabulary and in traad-sim's.
PARAMS = dict(v0=30.0, T=1.0, a=1.0, b=1.5, delta=4.0, s0=2.0, l=5.0, be=9.0, vmax=55.55)
# SUMO 1.15's passenger car with its default Krauss (lane speed = vmax = 50 km/h); b_e > b, so
# SUMO's emergency-braking branch of the safe speed is exercised.
KRAUSS = dict(a=2.6, b=4.5, be=9.0, tau=1.0, s0=2.5, l=5.0, vmax=13.89)


def lane_speed(model):
    return PARAMS["v0"] if model == "idm" else KRAUSS["vmax"]


def vtype_xml(model, stepping, sigma):
    if model == "idm":
        p = PARAMS
        return (f'  <vType id="car" carFollowModel="IDM" accel="{p["a"]}" decel="{p["b"]}" '
                f'emergencyDecel="{p["be"]}" apparentDecel="{p["be"]}" tau="{p["T"]}" minGap="{p["s0"]}" '
                f'length="{p["l"]}" maxSpeed="{p["vmax"]}" delta="{p["delta"]}" stepping="{stepping!r}" '
                f'speedFactor="1" speedDev="0" sigma="0"/>')
    k = KRAUSS
    return (f'  <vType id="car" carFollowModel="Krauss" accel="{k["a"]}" decel="{k["b"]}" '
            f'emergencyDecel="{k["be"]}" apparentDecel="{k["b"]}" tau="{k["tau"]}" minGap="{k["s0"]}" '
            f'length="{k["l"]}" maxSpeed="{k["vmax"]}" sigma="{sigma!r}" speedFactor="1" speedDev="0"/>')


def traad_model_lines(model, stepping, sigma):
    """The model's lines of the traad-sim scenario: the same parameters as the vType."""
    if model == "idm":
        p = PARAMS
        keys = [("model", "idm"), ("desired_speed", p["v0"]), ("time_headway", p["T"]), ("max_acceleration", p["a"]),
                ("comfortable_deceleration", p["b"]), ("delta", p["delta"]), ("min_gap", p["s0"]),
                ("vehicle_length", p["l"]), ("integrator", "sumo"), ("stepping", stepping),
                ("emergency_deceleration", p["be"]), ("max_speed", p["vmax"])]
    else:
        k = KRAUSS
        keys = [("model", "krauss"), ("max_acceleration", k["a"]), ("comfortable_deceleration", k["b"]),
                ("emergency_deceleration", k["be"]), ("time_headway", k["tau"]), ("min_gap", k["s0"]),
                ("vehicle_length", k["l"]), ("max_speed", k["vmax"]), ("sigma", sigma), ("integrator", "map")]
    return "".join(f"{key} = {value if isinstance(value, str) else repr(value)}\n" for key, value in keys)


def initial_state(n, length, speed):
    """Evenly spaced, nudged deterministically (positions to 1e-2 m, speeds to 1e-2 m/s)."""
    state = []
    for i in range(n):
        x = (n - 1 - i) * length / n + 0.8 * math.sin(1.3 * i)
        v = max(0.0, speed + 0.5 * math.cos(0.7 * i)) if speed > 0.0 else 0.0
        state.append((f"v{i}", round(x % length, 2), round(v, 2)))
    return state


def write_net(work, length, edges, v0):
    """A ring of `edges` edges of declared length length/edges; returns SUMO's lane lengths as
    netconvert wrote them (it rounds to 1e-2 m), which are the ring traad must use."""
    radius = length / (2.0 * math.pi)
    nodes = ["<nodes>"]
    for k in range(edges):
        th = 2.0 * math.pi * k / edges
        nodes.append(f'  <node id="n{k}" x="{radius * math.cos(th):.6f}" y="{radius * math.sin(th):.6f}" type="priority"/>')
    nodes.append("</nodes>")
    (work / "ring.nod.xml").write_text("\n".join(nodes) + "\n")
    xml_edges = ["<edges>"]
    for k in range(edges):
        shape = []
        for j in range(9):
            th = 2.0 * math.pi * (k + j / 8.0) / edges
            shape.append(f"{radius * math.cos(th):.6f},{radius * math.sin(th):.6f}")
        xml_edges.append(
            f'  <edge id="e{k}" from="n{k}" to="n{(k + 1) % edges}" numLanes="1" speed="{v0!r}" '
            f'length="{length / edges!r}" shape="{" ".join(shape)}"/>')
    xml_edges.append("</edges>")
    (work / "ring.edg.xml").write_text("\n".join(xml_edges) + "\n")
    run([shutil.which("netconvert"), "--node-files", "ring.nod.xml", "--edge-files", "ring.edg.xml",
         "--no-internal-links", "true", "--no-turnarounds", "true", "--output-file", "ring.net.xml"], work)
    lanes = {lane.get("id"): float(lane.get("length")) for lane in ET.parse(work / "ring.net.xml").iter("lane")}
    return [lanes[f"e{k}_0"] for k in range(edges)]


def write_scenario(work, state, offsets, dt, steps, vtype, laps):
    """Routes (one vType, every vehicle departing at t = 0) and the sumocfg."""
    edges = len(offsets)
    routes = ['<routes>', vtype]
    for vid, x, v in state:
        k = max(j for j in range(edges) if offsets[j] <= x)
        route = " ".join(f"e{(k + j) % edges}" for j in range(edges * laps))
        routes.append(f'  <vehicle id="{vid}" type="car" depart="0" departLane="0" departPos="{x - offsets[k]!r}" '
                      f'departSpeed="{v!r}" insertionChecks="none"><route edges="{route}"/></vehicle>')
    routes.append("</routes>")
    (work / "ring.rou.xml").write_text("\n".join(routes) + "\n")
    end = (steps + 1) * dt  # --end stops before end: the last step simulated is steps * dt
    (work / "ring.sumocfg").write_text(f"""<configuration>
  <input><net-file value="ring.net.xml"/><route-files value="ring.rou.xml"/></input>
  <time><begin value="0"/><end value="{end!r}"/><step-length value="{dt!r}"/></time>
  <processing><time-to-teleport value="-1"/><collision.action value="warn"/>
    <collision.mingap-factor value="0"/></processing>
  <output><fcd-output value="fcd.xml"/><precision value="8"/></output>
  <report><no-step-log value="true"/><verbose value="false"/></report>
</configuration>
""")


def run(cmd, cwd):
    env = dict(os.environ)
    if "SUMO_HOME" not in env and pathlib.Path("/usr/share/sumo").is_dir():
        env["SUMO_HOME"] = "/usr/share/sumo"  # Debian's location; SUMO warns without it
    out = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, env=env)
    if out.returncode != 0:
        raise RuntimeError(f"{' '.join(map(str, cmd))} failed ({out.returncode}):\n{out.stdout}\n{out.stderr}")
    return out


def read_fcd(path, offsets, length, initial):
    """{time: {id: (unwrapped x, v)}} from SUMO's FCD output."""
    last = {vid: x for vid, x, _ in initial}
    traces = {}
    for _, elem in ET.iterparse(path, events=("end",)):
        if elem.tag != "timestep":
            continue
        t = round(float(elem.get("time")), 6)
        step = {}
        for veh in elem.findall("vehicle"):
            vid = veh.get("id")
            edge = int(veh.get("lane").split("_")[0][1:])
            ring_x = offsets[edge] + float(veh.get("pos"))
            prev = last[vid]
            # Unwrap: a step moves a vehicle by far less than half a lap (and FCD rounds to 1e-8).
            x = prev + ((ring_x - prev + 0.5 * length) % length - 0.5 * length)
            last[vid] = x
            step[vid] = (x, float(veh.get("speed")))
        traces[t] = step
        elem.clear()
    return traces


def read_traad(path):
    traces = {}
    with open(path) as f:
        next(f)
        for line in f:
            t, vid, x, v, _ = line.rstrip("\n").split(",")
            traces.setdefault(round(float(t), 6), {})[vid] = (float(x), float(v))
    return traces


def simulate(traad_sim, work, model="idm", stepping=0.25, steps=3000, vehicles=22, length=260.0, edges=4,
             speed=0.0, dt=0.1, sigma=0.0, seed=1):
    """Runs both simulators on one ring; returns their traces {t: {id: (x, v)}} (traad's, SUMO's),
    the sorted times, SUMO's ring length, its version line and its warnings."""
    work = pathlib.Path(work).resolve()
    work.mkdir(parents=True, exist_ok=True)
    traad_sim = str(pathlib.Path(traad_sim).resolve())  # the runs happen inside `work`
    lanes = write_net(work, length, edges, lane_speed(model))
    offsets = [sum(lanes[:k]) for k in range(edges)]
    length = sum(lanes)  # SUMO's ring, as netconvert rounded it
    state = initial_state(vehicles, length, speed)
    laps = int(steps * dt * lane_speed(model) / length) + 2
    write_scenario(work, state, offsets, dt, steps, vtype_xml(model, stepping, sigma), laps)
    sumo = run([shutil.which("sumo"), "-c", "ring.sumocfg", "--seed", str(seed)], work)
    version = run([shutil.which("sumo"), "--version"], work).stdout.splitlines()[0]

    (work / "initial.csv").write_text("id,x,v\n" + "".join(f"{vid},{x!r},{v!r}\n" for vid, x, v in state))
    (work / "ring.txt").write_text(f"""# generated by tests/sumo/sumo_ring.py: the SUMO ring in traad
road = ring
length = {length!r}
{traad_model_lines(model, stepping, sigma)}dt = {dt!r}
steps = {steps}
seed = {seed}
initial = initial.csv
""")
    run([traad_sim, str(work / "ring.txt"), "-o", str(work / "traad.csv")], work)

    ours = read_traad(work / "traad.csv")
    theirs = read_fcd(work / "fcd.xml", offsets, length, state)
    times = sorted(ours)
    if len(times) != steps + 1 or sorted(theirs) != times:
        raise RuntimeError(f"time grids differ: traad {len(times)} states, SUMO {len(theirs)}")
    for t in times:
        if set(ours[t]) != set(theirs[t]):
            raise RuntimeError(f"t = {t}: vehicles differ (SUMO inserted or removed some): "
                               f"{sorted(set(ours[t]) ^ set(theirs[t]))}")
    warnings = [line for line in sumo.stderr.splitlines() if "Warning" in line or "Error" in line]
    return ours, theirs, times, length, version, warnings


GOLDEN_EVERY = 100  # steps between the states a golden file keeps


def write_golden(path, command, model, stepping, steps, dt, length, version, initial, theirs, times):
    """SUMO's trace of one σ = 0 case as a golden file that tests/sumo_golden/ replays without SUMO:
    '#' comment lines, `key,value` lines (the ring, the time grid, the model's parameters), a
    blank line, then `t,id,x,v` rows: at t = 0 the initial state both simulators start from, then
    SUMO's FCD state every GOLDEN_EVERY steps (x unwrapped arc length, m; v m/s; 8 decimals)."""
    params = PARAMS if model == "idm" else KRAUSS
    lines = [f"# {version}: {command}",
             f"# SUMO's FCD every {GOLDEN_EVERY} steps; regenerate with tests/sumo/sumo_ring.py ... --golden FILE",
             f"model,{model}", f"length,{length!r}", f"dt,{dt!r}", f"steps,{steps}", f"every,{GOLDEN_EVERY}"]
    if model == "idm":
        lines.append(f"stepping,{stepping!r}")
    lines += [f"{key},{value!r}" for key, value in params.items()]
    lines += ["", "t,id,x,v"]
    lines += [f"0,{vid},{x!r},{v!r}" for vid, x, v in initial]
    for k in range(GOLDEN_EVERY, steps + 1, GOLDEN_EVERY):
        t = times[k]
        lines += [f"{t!r},{vid},{theirs[t][vid][0]:.8f},{theirs[t][vid][1]:.8f}" for vid, _, _ in initial]
    pathlib.Path(path).write_text("\n".join(lines) + "\n")


def run_case(traad_sim, work, model="idm", stepping=0.25, steps=3000, vehicles=22, length=260.0, edges=4,
             speed=0.0, dt=0.1, golden=None):
    """Trace agreement (σ = 0): returns the comparison (dict) and the per-step maxima (list);
    with `golden` (a path) also writes SUMO's trace as a golden file (write_golden)."""
    ours, theirs, times, length, version, warnings = simulate(traad_sim, work, model, stepping, steps, vehicles,
                                                              length, edges, speed, dt)
    if golden:
        argv = sys.argv[1:]
        kept = [a for k, a in enumerate(argv) if a not in ("--traad-sim", "--work", "--golden")
                and (k == 0 or argv[k - 1] not in ("--traad-sim", "--work", "--golden"))]
        write_golden(golden, "sumo_ring.py " + " ".join(kept), model, stepping, steps, dt, length, version,
                     initial_state(vehicles, length, speed), theirs, times)
    series = []
    stopped = sum(1 for t in times[1:] for vid in theirs[t] if theirs[t][vid][1] == 0.0)
    sq_x = sq_v = 0.0
    count = 0
    for t in times:
        a, b = ours[t], theirs[t]
        dx = [abs(a[vid][0] - b[vid][0]) for vid in a]
        dv = [abs(a[vid][1] - b[vid][1]) for vid in a]
        sq_x += sum(d * d for d in dx)
        sq_v += sum(d * d for d in dv)
        count += len(dx)
        mean_v = sum(b[vid][1] for vid in b) / len(b)
        series.append((t, max(dx), max(dv), mean_v, min(b[vid][1] for vid in b), max(b[vid][1] for vid in b)))
    result = {
        "sumo_version": version,
        "model": model,
        "stepping": stepping,
        "substeps": max(1, int(dt / stepping + 0.5)),
        "vehicles": vehicles, "length": length, "edges": edges, "initial_speed": speed, "dt": dt, "steps": steps,
        "stopped_vehicle_states": stopped,
        "max_abs_dx": max(s[1] for s in series), "max_abs_dv": max(s[2] for s in series),
        "rms_dx": math.sqrt(sq_x / count), "rms_dv": math.sqrt(sq_v / count),
        "final_max_abs_dx": series[-1][1], "final_max_abs_dv": series[-1][2],
        "final_speed_min": series[-1][4], "final_speed_max": series[-1][5],
        "max_position": max(x for x, _ in ours[times[-1]].values()),
        "sumo_warnings": warnings,
    }
    return result, series


def speed_moments(trace, times):
    """Per time: the mean and the (population) standard deviation of the vehicles' speeds."""
    out = []
    for t in times:
        v = [xv[1] for xv in trace[t].values()]
        m = sum(v) / len(v)
        out.append((m, math.sqrt(sum((u - m) ** 2 for u in v) / len(v))))
    return out


def mean_and_se(values):
    m = sum(values) / len(values)
    if len(values) < 2:
        return m, float("nan")
    var = sum((u - m) ** 2 for u in values) / (len(values) - 1)
    return m, math.sqrt(var / len(values))


def run_distribution(traad_sim, work, sigma, replicas=10, warmup=100.0, steps=3000, vehicles=22, length=260.0,
                     edges=4, speed=0.0, dt=0.1):
    """Krauss with σ > 0 in distribution: R runs of each simulator (seeds 1 … R; the two draw
    different random numbers), each reduced to the time average, over warmup <= t <= steps·dt, of
    the mean and of the standard deviation of the vehicles' speeds. Returns the comparison (dict)
    and per time the replica-averaged mean and standard deviation (traad's, SUMO's)."""
    per_run = {"traad": [], "sumo": []}
    curves = None
    version = None
    for r in range(1, replicas + 1):
        ours, theirs, times, ring, version, _ = simulate(traad_sim, pathlib.Path(work) / f"seed{r}", "krauss", 0.25,
                                                         steps, vehicles, length, edges, speed, dt, sigma, r)
        late = [k for k, t in enumerate(times) if t >= warmup - 1e-9]
        for name, trace in (("traad", ours), ("sumo", theirs)):
            moments = speed_moments(trace, times)
            per_run[name].append((sum(moments[k][0] for k in late) / len(late),
                                  sum(moments[k][1] for k in late) / len(late)))
            if curves is None:
                curves = {"t": times, "traad": [[0.0, 0.0] for _ in times], "sumo": [[0.0, 0.0] for _ in times]}
            for k, (m, sd) in enumerate(moments):
                curves[name][k][0] += m / replicas
                curves[name][k][1] += sd / replicas
    result = {"sumo_version": version, "model": "krauss", "sigma": sigma, "replicas": replicas, "warmup": warmup,
              "vehicles": vehicles, "length": ring, "edges": edges, "initial_speed": speed, "dt": dt,
              "steps": steps}
    for name in ("traad", "sumo"):
        for j, what in ((0, "mean_speed"), (1, "speed_std")):
            m, se = mean_and_se([run[j] for run in per_run[name]])
            result[f"{name}_{what}"] = m
            result[f"{name}_{what}_se"] = se
            result[f"{name}_{what}_runs"] = [run[j] for run in per_run[name]]
    for what in ("mean_speed", "speed_std"):
        result[f"rel_diff_{what}"] = abs(result[f"traad_{what}"] - result[f"sumo_{what}"]) / result[f"sumo_{what}"]
    series = [(t, *curves["traad"][k], *curves["sumo"][k]) for k, t in enumerate(curves["t"])]
    return result, series


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--traad-sim", required=True)
    ap.add_argument("--model", choices=("idm", "krauss"), default="idm")
    ap.add_argument("--stepping", type=float, default=0.25, help="SUMO's IDM sub-step (s); IDM only")
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--vehicles", type=int, default=22)
    ap.add_argument("--length", type=float, default=260.0)
    ap.add_argument("--edges", type=int, default=4)
    ap.add_argument("--speed", type=float, default=0.0, help="initial speed (m/s), nudged per vehicle")
    ap.add_argument("--tolerance", type=float, default=1e-5, help="trace agreement, m and m/s (sigma = 0)")
    ap.add_argument("--sigma", type=float, default=0.0, help="Krauss dawdling; > 0 compares distributions")
    ap.add_argument("--replicas", type=int, default=10, help="seeds per simulator (sigma > 0)")
    ap.add_argument("--warmup", type=float, default=100.0, help="seconds left out of the averages (sigma > 0)")
    ap.add_argument("--relative-tolerance", type=float, default=0.05,
                    help="allowed |traad - SUMO| / SUMO of the mean speed and of the speed spread (sigma > 0)")
    ap.add_argument("--work", default="sumo_ring_work")
    ap.add_argument("--json")
    ap.add_argument("--series")
    ap.add_argument("--golden", help="also write SUMO's trace as a golden file (sigma = 0; tests/sumo_golden/)")
    args = ap.parse_args()
    if args.sigma > 0.0 and args.model != "krauss":
        ap.error("--sigma > 0 is for --model krauss (SUMO's IDM here has no dawdling)")
    missing = [tool for tool in ("sumo", "netconvert") if shutil.which(tool) is None]
    if missing:
        if os.environ.get("TRAAD_REQUIRE_SUMO") == "1":
            print(f"FAILED: {' and '.join(missing)} not found, and TRAAD_REQUIRE_SUMO=1 forbids skipping "
                  f"(`make test` installs SUMO with `scripts/install-deps.sh --sumo`)")
            return 1
        print(f"SKIP: {' and '.join(missing)} not found; install SUMO with `scripts/install-deps.sh --sumo` "
              f"(`make test` does)")
        return SKIP
    try:
        if args.sigma > 0.0:
            result, series = run_distribution(args.traad_sim, args.work, args.sigma, args.replicas, args.warmup,
                                              args.steps, args.vehicles, args.length, args.edges, args.speed)
            header = "t,traad_mean_v,traad_std_v,sumo_mean_v,sumo_std_v"
        else:
            result, series = run_case(args.traad_sim, args.work, args.model, args.stepping, args.steps,
                                      args.vehicles, args.length, args.edges, args.speed, golden=args.golden)
            header = "t,max_abs_dx,max_abs_dv,mean_v,min_v,max_v"
    except RuntimeError as e:
        print(f"FAILED: {e}")
        return 1
    print(json.dumps(result, indent=2))
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
    if args.series:
        with open(args.series, "w") as f:
            f.write(header + "\n")
            for row in series:
                f.write(",".join(repr(x) for x in row) + "\n")
    if args.sigma > 0.0:
        tol = args.relative_tolerance
        ok = result["rel_diff_mean_speed"] <= tol and result["rel_diff_speed_std"] <= tol
        print(("AGREE" if ok else "DISAGREE") + f" in distribution within {tol:g} (relative), sigma = {args.sigma:g}, "
              f"{args.replicas} seeds each: mean speed traad {result['traad_mean_speed']:.4f} vs SUMO "
              f"{result['sumo_mean_speed']:.4f} m/s, spread {result['traad_speed_std']:.4f} vs "
              f"{result['sumo_speed_std']:.4f} m/s")
        return 0 if ok else 1
    ok = result["max_abs_dx"] <= args.tolerance and result["max_abs_dv"] <= args.tolerance
    what = f"K = {result['substeps']}" if args.model == "idm" else "Krauss, sigma = 0"
    print(("AGREE" if ok else "DISAGREE") + f" within {args.tolerance:g} m and m/s over {args.steps} steps "
          f"({what}): max |dx| = {result['max_abs_dx']:.3g} m, max |dv| = {result['max_abs_dv']:.3g} m/s")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
