#!/usr/bin/env python3
"""FLOW's path: SUMO stepped over TraCI on the ring of bench/env_step.cpp's `env_step/ring/1`.

Usage: /usr/bin/python3 bench/traci_ring.py <out.json> [--steps N (5000)] [--quick (1000)]

The scenario is FLOW's "stabilizing the ring" on a 260 m ring: 22 vehicles of FLOW's IDM
(tests/sumo/sumo_ring.py writes the network and the vehicle type), placed as RingEnv resets
them (x_i = (N − 1 − i)(260 − 50)/N, standing), vehicle v0 the controlled one. Each step is
what FLOW's environment does through TraCI at least once per step:

    traci.vehicle.setSpeed(v0, target)          the controlled vehicle's command
    traci.simulationStep()                      SUMO advances dt = 0.1 s
    getPosition(id), getSpeed(id) for every id  the state for the observation and the reward

`traci_ring_step/22` reads with one getter call per value (2N calls a step);
`traci_ring_step_subscribed/22` subscribes to position and speed once and reads
getAllSubscriptionResults() each step (FLOW's kernel subscribes). N steps are timed after 100
warm-up steps; sumo runs as a child process (the usual `traci.start`), so the time is wall time
of the whole round trip. Writes Google-Benchmark-shaped JSON ({"context", "benchmarks": [{"name",
"real_time", "time_unit", "iterations"}]}) for bench/report.py. Exits 0 without writing anything
when sumo or traci is not installed.
"""
import json
import math
import os
import pathlib
import shutil
import sys
import tempfile
import time

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests" / "sumo"))
sys.path.append("/usr/share/sumo/tools")

VEHICLES = 22
LENGTH = 260.0
BUNCHING = 50.0
DT = 0.1
EDGES = 4


def write_case(work, steps):
    import sumo_ring  # tests/sumo/sumo_ring.py: the network and the vehicle type

    lanes = sumo_ring.write_net(work, LENGTH, EDGES, sumo_ring.PARAMS["v0"])
    offsets = [sum(lanes[:k]) for k in range(EDGES)]
    length = sum(lanes)
    n = VEHICLES
    state = [(f"v{i}", round((n - 1 - i) * (length - BUNCHING) / n, 2), 0.0) for i in range(n)]
    laps = int((steps + 200) * DT * sumo_ring.PARAMS["v0"] / length) + 2
    sumo_ring.write_scenario(work, state, offsets, DT, steps, sumo_ring.vtype_xml("idm", 1.0, 0.0), laps)
    # The same configuration without the FCD output and without an end time: TraCI drives it.
    (work / "ring.sumocfg").write_text(f"""<configuration>
  <input><net-file value="ring.net.xml"/><route-files value="ring.rou.xml"/></input>
  <time><begin value="0"/><step-length value="{DT!r}"/></time>
  <processing><time-to-teleport value="-1"/><collision.action value="warn"/></processing>
  <report><no-step-log value="true"/><verbose value="false"/><no-warnings value="true"/></report>
</configuration>
""")
    return length


def run(traci, cfg, steps, subscribed):
    traci.start([shutil.which("sumo"), "-c", str(cfg)])
    try:
        traci.simulationStep()  # every vehicle departs at t = 0
        ids = list(traci.vehicle.getIDList())
        if len(ids) != VEHICLES:
            raise RuntimeError(f"expected {VEHICLES} vehicles in SUMO, got {len(ids)}")
        tc = traci.constants
        if subscribed:
            for vid in ids:
                traci.vehicle.subscribe(vid, [tc.VAR_POSITION, tc.VAR_SPEED])
        sink = 0.0

        def step(k):
            nonlocal sink
            traci.vehicle.setSpeed("v0", 5.0 + 2.0 * math.sin(0.05 * k))
            traci.simulationStep()
            if subscribed:
                res = traci.vehicle.getAllSubscriptionResults()
                for vid in ids:
                    r = res[vid]
                    sink += r[tc.VAR_POSITION][0] + r[tc.VAR_SPEED]
            else:
                for vid in ids:
                    sink += traci.vehicle.getPosition(vid)[0] + traci.vehicle.getSpeed(vid)

        for k in range(100):
            step(k)
        t0 = time.perf_counter()
        for k in range(steps):
            step(100 + k)
        elapsed = time.perf_counter() - t0
        if not math.isfinite(sink):
            raise RuntimeError("non-finite state read from SUMO")
        return elapsed
    finally:
        traci.close()


def main() -> int:
    args = sys.argv[1:]
    if not args or args[0].startswith("-"):
        print(__doc__.split("\n\n")[1], file=sys.stderr)
        return 2
    out = args[0]
    steps = 5000
    if "--quick" in args:
        steps = 1000
    if "--steps" in args:
        steps = int(args[args.index("--steps") + 1])
    try:
        import traci  # noqa: F401
    except ImportError:
        print("traci_ring.py: traci not importable (install sumo-tools): skipping, no file written", file=sys.stderr)
        return 0
    if shutil.which("sumo") is None or shutil.which("netconvert") is None:
        print("traci_ring.py: sumo/netconvert not installed: skipping, no file written", file=sys.stderr)
        return 0
    os.environ.setdefault("SUMO_HOME", "/usr/share/sumo")

    results = []
    with tempfile.TemporaryDirectory(prefix="traci_ring_") as tmp:
        work = pathlib.Path(tmp)
        length = write_case(work, steps)
        for name, subscribed in (("traci_ring_step", False), ("traci_ring_step_subscribed", True)):
            elapsed = run(traci, work / "ring.sumocfg", steps, subscribed)
            results.append({"name": f"{name}/{VEHICLES}", "real_time": elapsed / steps * 1e9, "time_unit": "ns",
                            "iterations": steps})
            print(f"{name}/{VEHICLES}: {steps / elapsed:.0f} steps/s", file=sys.stderr)
        version = os.popen(f"{shutil.which('sumo')} --version").read().splitlines()[0]

    context = {"date": time.strftime("%Y-%m-%dT%H:%M:%S"), "sumo": version, "ring_length": length,
               "vehicles": VEHICLES, "dt": DT, "steps": steps,
               "command": " ".join(["/usr/bin/python3 bench/traci_ring.py bench/results/traci.json"] + args[1:])}
    with open(out, "w") as f:
        json.dump({"context": context, "benchmarks": results}, f, indent=1)
    print(f"wrote {out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
