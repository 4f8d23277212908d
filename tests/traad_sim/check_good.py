#!/usr/bin/env python3
"""Runs traad-sim on one scenario of tests/traad_sim/good/ and checks its output independently.

Usage: check_good.py <traad-sim> <good dir> <case> <work dir>

For a trace, every step is recomputed here from the previous row set — the IDM with explicit
Euler, or SUMO's IDM speed map with x' = x + v' dt, written again from docs/traad-sim.md and
include/traad/models/*.hpp — and must match the trace to 1e-12 (positions from speeds exactly).
Times must be k*dt, `a` the realised (v(t) - v(t - dt))/dt, rows ordered front-most first.
"""
import csv
import math
import pathlib
import subprocess
import sys

FLOW = dict(v0=30.0, T=1.0, a=1.0, b=1.5, delta=4.0, s0=2.0, l=5.0)
TREIBER = dict(v0=120.0 / 3.6, T=1.6, a=0.73, b=1.67, delta=4.0, s0=2.0, l=5.0)


def idm_acceleration(p, v, vl, gap, floor):
    c = 1.0 / (2.0 * math.sqrt(p["a"] * p["b"]))
    i = v * p["T"] + v * (v - vl) * c
    if floor:
        i = max(0.0, i)
    r = v * (1.0 / p["v0"])
    q = (p["s0"] + i) * (1.0 / gap)
    return p["a"] * (1.0 - (r * r * r) * r - q * q)


def sumo_loop(p, u, vl, gap, g0, dt, k):
    tsab = 2.0 * math.sqrt(p["a"] * p["b"])
    for _ in range(k):
        dv = u - vl
        s = max(0.0, u * p["T"] + u * dv / tsab) + g0
        gap = max(0.001, gap)
        acc = p["a"] * (1.0 - (u / p["v0"]) ** p["delta"] - (s * s) / (gap * gap))
        u = max(0.0, u + acc * dt / k)
        gap = gap - max(0.0, (u - vl) * dt / k)
    return max(0.0, u)


def sumo_speed(p, v, vl, gap, dt, stepping, be, vmax):
    k = max(1, int(dt / stepping + 0.5))
    follow = math.inf if math.isinf(gap) else sumo_loop(p, v, vl, gap, p["s0"], dt, k)
    free = sumo_loop(p, v, p["v0"], 1e6, 0.0, dt, k)
    vpos = min(follow, free)
    d = max(p["b"], min(be, 1.5))
    vmin = min(max(v - d * dt, 0.0), max(vpos, max(v - be * dt, 0.0)))
    vmx = min(v + (p["v0"] - v) / dt * dt, min(v + p["a"] * dt, vmax), vpos)
    return max(vmin, vmx)


def leaders(road, length, xs, vs):
    """Spacing and leader speed of each vehicle (front-most first) on a lane or a ring."""
    n = len(xs)
    out = []
    for i in range(n):
        if i > 0:
            out.append((xs[i - 1] - xs[i], vs[i - 1]))
        elif road == "ring":
            out.append((xs[n - 1] - xs[0] + length, vs[n - 1]))
        else:
            out.append((math.inf, vs[0]))
    return out


def read_trace(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["t", "id", "x", "v", "a"], rows[0]
    steps = []
    for t, vid, x, v, a in rows[1:]:
        if not steps or steps[-1][0] != float(t):
            steps.append((float(t), []))
        steps[-1][1].append((vid, float(x), float(v), float(a)))
    return steps


def close(a, b, tol=1e-12):
    return abs(a - b) <= tol * max(1.0, abs(b))


def check_trace(steps, road, length, dt, n_steps, step_fn, initial=None, tol=1e-12):
    assert len(steps) == n_steps + 1, (len(steps), n_steps)
    ids = [r[0] for r in steps[0][1]]
    if initial is not None:
        assert [(r[0], r[1], r[2]) for r in steps[0][1]] == initial, steps[0][1]
    for k, (t, rows) in enumerate(steps):
        assert t == k * dt, (k, t)
        assert [r[0] for r in rows] == ids
        assert all(r[2] >= 0.0 for r in rows)
        if k == 0:
            assert all(r[3] == 0.0 for r in rows)
            continue
        prev = steps[k - 1][1]
        xs = [r[1] for r in prev]
        vs = [r[2] for r in prev]
        lead = leaders(road, length, xs, vs)
        for i, (vid, x, v, a) in enumerate(rows):
            x_exp, v_exp = step_fn(xs[i], vs[i], lead[i][0], lead[i][1], v)
            assert close(v, v_exp, tol), (k, vid, v, v_exp)
            assert x == x_exp, (k, vid, x, x_exp)
            assert a == (v - vs[i]) / dt, (k, vid, a)
    print(f"{len(steps)} states of {len(ids)} vehicles recomputed")


def main() -> int:
    exe, good, case, work = sys.argv[1], pathlib.Path(sys.argv[2]), sys.argv[3], pathlib.Path(sys.argv[4])
    work.mkdir(parents=True, exist_ok=True)
    out = work / f"{case}.csv"
    run = subprocess.run([exe, str(good / f"{case}.txt"), "-o", str(out)], capture_output=True, text=True)
    if run.returncode != 0:
        print(run.stderr)
        return 1

    if case == "ring_euler":
        p, dt = FLOW, 0.1

        def step(x, v, spacing, vl, _):
            return x + v * dt, max(0.0, v + idm_acceleration(p, v, vl, spacing - p["l"], False) * dt)

        check_trace(read_trace(out), "ring", 260.0, dt, 200, step)
    elif case in ("ring_sumo", "ring_sumo_libm"):
        p, dt = FLOW, 0.1

        def step(x, v, spacing, vl, v_traced):
            # x' = x + v' dt with the traced v' (so a last-bit difference in v' stays in v').
            return x + v_traced * dt, sumo_speed(p, v, vl, spacing - p["l"], dt, 0.025, 9.0, 55.55)

        initial = [("car_a", 71.25, 0.0), ("car_b", 40.0, 5.5), ("car_c", 10.5, 3.0)]
        # libm_power = true: traad calls pow as SUMO and this script do, so v' is the same bits.
        check_trace(read_trace(out), "ring", 100.0, dt, 300, step, initial,
                    tol=0.0 if case == "ring_sumo_libm" else 1e-12)
    elif case == "lane":
        p, dt = TREIBER, 0.05

        def step(x, v, spacing, vl, _):
            return x + v * dt, max(0.0, v + idm_acceleration(p, v, vl, spacing - p["l"], True) * dt)

        initial = [("lead", 100.0, 20.0), ("mid", 60.0, 25.0), ("last", 20.0, 30.0)]
        check_trace(read_trace(out), "lane", 0.0, dt, 100, step, initial)
    elif case == "figure_eight_summary":
        with open(out, newline="") as f:
            rows = dict(list(csv.reader(f))[1:])
        assert int(rows["vehicles"]) == 14 and int(rows["steps"]) == 1500, rows
        assert float(rows["t_end"]) == 1500 * 0.1
        assert float(rows["min_gap"]) > 0.0
        assert 3.0 < float(rows["final_mean_speed"]) < 8.0, rows
        print("summary:", rows)
    else:
        print("unknown case", case)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
