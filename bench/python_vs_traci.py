#!/usr/bin/env python3
"""Steps per second from Python: traad's ring environments against SUMO over TraCI, one run.

Usage: PYTHONPATH=<build>/python /usr/bin/python3 bench/python_vs_traci.py <out.json> [--steps N]

Measured in the same process, one after the other, on FLOW's ring (22 vehicles):
  traci_getters      SUMO over TraCI, setSpeed + simulationStep + 2N getters (bench/traci_ring.py)
  traci_subscribed   the same with position/speed subscriptions (FLOW's kernel)
  traad_env          traad.RingEnv.step: one environment, the Gymnasium 5-tuple with its gradients
  traad_vector_B_P   traad.RingVectorEnv(B, threads=P).step: B environment-steps per call
A vector step counts each of its B environments (as Gymnasium's vector environments are counted).
Wall-clock rates and, for traad, rates per CPU second of this process (steadier on a shared machine;
the per-core figure the Python target is stated in).
Prints a markdown table (docs/python.md quotes it) and writes JSON. The TraCI rows are skipped when
SUMO or traci is not installed.
"""
import json
import os
import pathlib
import shutil
import sys
import tempfile
import time

import numpy as np

import traad

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))


def time_env(steps):
    env = traad.RingEnv()
    env.reset(seed=1)
    actions = [np.array([a]) for a in np.linspace(-0.5, 0.5, 8)]
    done = 0
    t0, c0 = time.perf_counter(), time.process_time()
    while done < steps:
        _, _, terminated, truncated, _ = env.step(actions[done % 8])
        done += 1
        if terminated or truncated:
            env.reset()
    return done / (time.perf_counter() - t0), done / (time.process_time() - c0)


def time_vector(steps, count, threads):
    envs = traad.RingVectorEnv(num_envs=count, seed=1, threads=threads)
    envs.reset()
    actions = [np.full(count, a) for a in np.linspace(-0.5, 0.5, 8)]
    calls = max(1, steps // count)
    t0, c0 = time.perf_counter(), time.process_time()
    for k in range(calls):
        envs.step(actions[k % 8])
    return calls * count / (time.perf_counter() - t0), calls * count / (time.process_time() - c0)


def time_traci(steps):
    try:
        import traci
        import traci_ring
    except ImportError:
        return {}
    if shutil.which("sumo") is None or shutil.which("netconvert") is None:
        return {}
    os.environ.setdefault("SUMO_HOME", "/usr/share/sumo")
    out = {}
    with tempfile.TemporaryDirectory(prefix="python_vs_traci_") as tmp:
        work = pathlib.Path(tmp)
        traci_ring.write_case(work, steps)
        for name, subscribed in (("traci_getters", False), ("traci_subscribed", True)):
            out[name] = (steps / traci_ring.run(traci, work / "ring.sumocfg", steps, subscribed), None)
    return out


def main():
    if len(sys.argv) < 2:
        print(__doc__.split("\n\n")[1], file=sys.stderr)
        return 2
    steps = int(sys.argv[sys.argv.index("--steps") + 1]) if "--steps" in sys.argv else 5000
    sys.path.append("/usr/share/sumo/tools")
    rates = time_traci(steps)
    rates["traad_env"] = time_env(20 * steps)
    for count, threads in ((64, 1), (64, 2)):
        rates[f"traad_vector_{count}_{threads}"] = time_vector(200 * steps, count, threads)
    context = {"date": time.strftime("%Y-%m-%dT%H:%M:%S"), "steps": steps, "load_average": os.getloadavg(),
               "command": "PYTHONPATH=<build>/python /usr/bin/python3 bench/python_vs_traci.py " + " ".join(sys.argv[1:])}
    with open(sys.argv[1], "w") as f:
        json.dump({"context": context, "steps_per_second": rates}, f, indent=1)
    base = rates["traci_subscribed"][0] if "traci_subscribed" in rates else None
    print(f"Measured {context['date']}, load average {context['load_average'][0]:.1f} on "
          f"{os.cpu_count()} CPUs.\n")
    print("| from Python | environment-steps/s (wall) | per CPU second of the Python process | × SUMO over TraCI (subscriptions, wall) |")
    print("|---|---|---|---|")
    for name, (rate, cpu_rate) in rates.items():
        ratio = f"{rate / base:.3g}" if base else "—"
        cpu = f"{cpu_rate:.3g}" if cpu_rate else "— (SUMO runs in its own process)"
        print(f"| `{name}` | {rate:.3g} | {cpu} | {ratio} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
