#!/usr/bin/env python3
"""The same single-lane IDM ring in SUMO and in traad (traad-sim, integrator = sumo), from the
same initial state; compares every vehicle's position and speed at every step.

Usage:
  sumo_ring.py --traad-sim PATH [--stepping S] [--steps N] [--vehicles N] [--length M]
               [--edges E] [--speed V] [--tolerance T] [--work DIR] [--json FILE] [--series FILE]

Exit status: 0 agreement within the tolerance, 1 disagreement or a failed run, 77 when `sumo`
or `netconvert` is not installed (CTest's SKIP_RETURN_CODE; `make test-sumo` installs them).

The SUMO scenario is generated here: a ring of E straight-drawn edges of equal declared length
(nodes on a circle, `--no-internal-links`, so vehicles pass from edge to edge with no junction
lane), one vehicle type with carFollowModel="IDM" and FLOW's parameters (speedFactor 1,
speedDev 0), every vehicle departing at t = 0 with its position and speed given (insertionChecks="none",
so a moving start is inserted as given) and a route of enough laps;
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


def write_scenario(work, state, offsets, dt, steps, stepping, laps):
    """Routes (one vType, every vehicle departing at t = 0) and the sumocfg."""
    p = PARAMS
    edges = len(offsets)
    routes = ['<routes>',
              f'  <vType id="idm" carFollowModel="IDM" accel="{p["a"]}" decel="{p["b"]}" '
              f'emergencyDecel="{p["be"]}" apparentDecel="{p["be"]}" tau="{p["T"]}" minGap="{p["s0"]}" '
              f'length="{p["l"]}" maxSpeed="{p["vmax"]}" delta="{p["delta"]}" stepping="{stepping!r}" '
              f'speedFactor="1" speedDev="0" sigma="0"/>']
    for vid, x, v in state:
        k = max(j for j in range(edges) if offsets[j] <= x)
        route = " ".join(f"e{(k + j) % edges}" for j in range(edges * laps))
        routes.append(f'  <vehicle id="{vid}" type="idm" depart="0" departLane="0" departPos="{x - offsets[k]!r}" '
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


def run_case(traad_sim, work, stepping=0.25, steps=3000, vehicles=22, length=260.0, edges=4, speed=0.0, dt=0.1):
    """Runs both simulators; returns the comparison (dict) and the per-step maxima (list)."""
    work = pathlib.Path(work).resolve()
    work.mkdir(parents=True, exist_ok=True)
    traad_sim = str(pathlib.Path(traad_sim).resolve())  # the runs happen inside `work`
    lanes = write_net(work, length, edges, PARAMS["v0"])
    offsets = [sum(lanes[:k]) for k in range(edges)]
    length = sum(lanes)  # SUMO's ring, as netconvert rounded it
    state = initial_state(vehicles, length, speed)
    laps = int(steps * dt * PARAMS["v0"] / length) + 2
    write_scenario(work, state, offsets, dt, steps, stepping, laps)
    sumo = run([shutil.which("sumo"), "-c", "ring.sumocfg"], work)
    version = run([shutil.which("sumo"), "--version"], work).stdout.splitlines()[0]

    p = PARAMS
    (work / "initial.csv").write_text("id,x,v\n" + "".join(f"{vid},{x!r},{v!r}\n" for vid, x, v in state))
    (work / "ring.txt").write_text(f"""# generated by tests/sumo/sumo_ring.py: the SUMO ring in traad
road = ring
length = {length!r}
model = idm
desired_speed = {p["v0"]!r}
time_headway = {p["T"]!r}
max_acceleration = {p["a"]!r}
comfortable_deceleration = {p["b"]!r}
delta = {p["delta"]!r}
min_gap = {p["s0"]!r}
vehicle_length = {p["l"]!r}
integrator = sumo
stepping = {stepping!r}
emergency_deceleration = {p["be"]!r}
max_speed = {p["vmax"]!r}
dt = {dt!r}
steps = {steps}
initial = initial.csv
""")
    run([traad_sim, str(work / "ring.txt"), "-o", str(work / "traad.csv")], work)

    ours = read_traad(work / "traad.csv")
    theirs = read_fcd(work / "fcd.xml", offsets, length, state)
    times = sorted(ours)
    if len(times) != steps + 1 or sorted(theirs) != times:
        raise RuntimeError(f"time grids differ: traad {len(times)} states, SUMO {len(theirs)}")
    series = []
    stopped = sum(1 for t in times[1:] for vid in theirs[t] if theirs[t][vid][1] == 0.0)
    sq_x = sq_v = 0.0
    count = 0
    for t in times:
        a, b = ours[t], theirs[t]
        if set(a) != set(b):
            raise RuntimeError(f"t = {t}: vehicles differ (SUMO inserted or removed some): {sorted(set(a) ^ set(b))}")
        dx = [abs(a[vid][0] - b[vid][0]) for vid in a]
        dv = [abs(a[vid][1] - b[vid][1]) for vid in a]
        sq_x += sum(d * d for d in dx)
        sq_v += sum(d * d for d in dv)
        count += len(dx)
        mean_v = sum(b[vid][1] for vid in b) / len(b)
        series.append((t, max(dx), max(dv), mean_v, min(b[vid][1] for vid in b), max(b[vid][1] for vid in b)))
    warnings = [line for line in sumo.stderr.splitlines() if "Warning" in line or "Error" in line]
    result = {
        "sumo_version": version,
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


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--traad-sim", required=True)
    ap.add_argument("--stepping", type=float, default=0.25)
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--vehicles", type=int, default=22)
    ap.add_argument("--length", type=float, default=260.0)
    ap.add_argument("--edges", type=int, default=4)
    ap.add_argument("--speed", type=float, default=0.0, help="initial speed (m/s), nudged per vehicle")
    ap.add_argument("--tolerance", type=float, default=1e-5)
    ap.add_argument("--work", default="sumo_ring_work")
    ap.add_argument("--json")
    ap.add_argument("--series")
    args = ap.parse_args()
    missing = [tool for tool in ("sumo", "netconvert") if shutil.which(tool) is None]
    if missing:
        print(f"SKIP: {' and '.join(missing)} not found; install SUMO with `scripts/install-deps.sh --sumo` "
              f"(or `make test-sumo`)")
        return SKIP
    try:
        result, series = run_case(args.traad_sim, args.work, args.stepping, args.steps, args.vehicles,
                                  args.length, args.edges, args.speed)
    except RuntimeError as e:
        print(f"FAILED: {e}")
        return 1
    print(json.dumps(result, indent=2))
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
    if args.series:
        with open(args.series, "w") as f:
            f.write("t,max_abs_dx,max_abs_dv,mean_v,min_v,max_v\n")
            for row in series:
                f.write(",".join(repr(x) for x in row) + "\n")
    ok = result["max_abs_dx"] <= args.tolerance and result["max_abs_dv"] <= args.tolerance
    print(("AGREE" if ok else "DISAGREE") + f" within {args.tolerance:g} m and m/s over {args.steps} steps "
          f"(K = {result['substeps']}): max |dx| = {result['max_abs_dx']:.3g} m, max |dv| = {result['max_abs_dv']:.3g} m/s")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
