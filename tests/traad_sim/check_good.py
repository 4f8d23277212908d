#!/usr/bin/env python3
"""Runs traad-sim on one scenario of tests/traad_sim/good/ and checks its output independently.

Usage: check_good.py <traad-sim> <good dir> <case> <work dir>

For a trace, every step is recomputed here from the previous row set — the IDM with explicit
Euler, or SUMO's IDM speed map with x' = x + v' dt, written again from docs/traad-sim.md and
include/traad/models/*.hpp — and must match the trace to 1e-12 (positions from speeds exactly).
Times must be k·dt printed in decimal (0.3, not 0.30000000000000004), `a` the realised
(v(t) - v(t - dt))/dt, rows ordered by id (digit runs by value). Also: the plain IDM's other
integrators (semi-implicit Euler, ballistic, RK4), a scenario with a UTF-8 byte-order mark,
--set and --every against the full run, and the SUMO-named scenarios against their twins.
"""
import csv
import decimal
import math
import pathlib
import re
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


def natural_key(vid):
    """traad-sim's row order: runs of digits by value ("car2" < "car10"), the rest by bytes."""
    parts = re.findall(r"\d+|\D+", vid)
    return [(0, int(p), "") if p.isdigit() else (1, 0, p) for p in parts], vid


def decimal_time(k, dt):
    """k·dt in decimal from dt's shortest decimal: 0.3, not 0.30000000000000004."""
    return format((decimal.Decimal(repr(dt)) * k).normalize(), "f")


def read_trace(path):
    """[(t text, [(id, x, v, a), ...]), ...] — one entry per recorded step."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["t", "id", "x", "v", "a"], rows[0]
    steps = []
    for t, vid, x, v, a in rows[1:]:
        if not steps or steps[-1][0] != t:
            steps.append((t, []))
        steps[-1][1].append((vid, float(x), float(v), float(a)))
    return steps


def close(a, b, tol=1e-12):
    return abs(a - b) <= tol * max(1.0, abs(b))


def per_vehicle(road, length, step_fn):
    """A whole-state step (front-most order) from step_fn(x, v, spacing, v_leader, v_traced)."""
    def advance(xs, vs, traced):
        lead = leaders(road, length, xs, vs)
        return [step_fn(xs[i], vs[i], lead[i][0], lead[i][1], traced[i]) for i in range(len(xs))]
    return advance


def check_trace(steps, dt, n_steps, advance, initial=None, tol=1e-12, exact_x=True, every=1):
    """Rows by id (natural order), t = k·dt in decimal, each step recomputed by advance(xs, vs,
    traced speeds) from the previous one (positions front-most first, as traad orders them)."""
    assert len(steps) == n_steps // every + 1, (len(steps), n_steps)
    ids = [r[0] for r in steps[0][1]]
    assert ids == sorted(ids, key=natural_key), ids
    if initial is not None:
        assert sorted((r[0], r[1], r[2]) for r in steps[0][1]) == sorted(initial), steps[0][1]
    front = sorted(range(len(ids)), key=lambda j: -steps[0][1][j][1])  # front-most first at t = 0
    for k, (t, rows) in enumerate(steps):
        assert t == decimal_time(k * every, dt), (k, t)
        assert [r[0] for r in rows] == ids
        assert all(r[2] >= 0.0 for r in rows)
        if k == 0:
            assert all(r[3] == 0.0 for r in rows)
            continue
        if every != 1:
            continue
        prev = [steps[k - 1][1][j] for j in front]
        cur = [rows[j] for j in front]
        xs, vs = [r[1] for r in prev], [r[2] for r in prev]
        expected = advance(xs, vs, [r[2] for r in cur])
        for i, (vid, x, v, a) in enumerate(cur):
            x_exp, v_exp = expected[i]
            assert close(v, v_exp, tol), (k, vid, v, v_exp)
            assert x == x_exp if exact_x else close(x, x_exp, tol), (k, vid, x, x_exp)
            assert a == (v - vs[i]) / dt, (k, vid, a)
    print(f"{len(steps)} states of {len(ids)} vehicles recomputed")


def rk4_advance(p, length, dt):
    """The classical RK4 on the ring: leaders at every stage state, only the result clipped."""
    def rhs(xs, vs):
        lead = leaders("ring", length, xs, vs)
        return [idm_acceleration(p, vs[i], lead[i][1], lead[i][0] - p["l"], False) for i in range(len(xs))]

    def advance(xs, vs, _):
        n = len(xs)
        sx, sv = [0.0] * n, [0.0] * n
        qx, qv = xs, vs
        for c, w in ((0.5, 1.0), (0.5, 2.0), (1.0, 2.0), (None, 1.0)):
            acc = rhs(qx, qv)
            sx = [sx[i] + w * qv[i] for i in range(n)]
            sv = [sv[i] + w * acc[i] for i in range(n)]
            if c is not None:
                qx = [xs[i] + c * dt * qv[i] for i in range(n)]
                qv = [vs[i] + c * dt * acc[i] for i in range(n)]
        return [(xs[i] + dt / 6.0 * sx[i], max(0.0, vs[i] + dt / 6.0 * sv[i])) for i in range(n)]
    return advance


def run_sim(exe, scenario, out, *args):
    run = subprocess.run([exe, str(scenario), "-o", str(out), *args], capture_output=True, text=True)
    if run.returncode != 0:
        print(run.stderr)
        raise SystemExit(1)
    return run


def main() -> int:
    exe, good, case, work = sys.argv[1], pathlib.Path(sys.argv[2]), sys.argv[3], pathlib.Path(sys.argv[4])
    work.mkdir(parents=True, exist_ok=True)
    out = work / f"{case}.csv"
    if case == "ring_euler_set":
        # --set overrides keys of the file, --every K keeps every K-th step of the same run.
        full = work / "ring_euler_set_full.csv"
        run_sim(exe, good / "ring_euler.txt", full, "--set", "steps=60", "--set", "seed=9")
        run_sim(exe, good / "ring_euler.txt", out, "--set", "steps=60", "--set", "seed=9", "--every", "7")
        run_sim(exe, good / "ring_euler.txt", work / "seed7.csv", "--set", "steps=0")
        p, dt = FLOW, 0.1
        full_steps = read_trace(full)
        check_trace(full_steps, dt, 60, per_vehicle("ring", 260.0, lambda x, v, s, vl, _: (
            x + v * dt, max(0.0, v + idm_acceleration(p, v, vl, s - p["l"], False) * dt))))
        strided = read_trace(out)
        assert strided == full_steps[::7], "--every 7 is not every 7th step of the full run"
        check_trace(strided, dt, 60, None, every=7)
        assert read_trace(work / "seed7.csv")[0] != full_steps[0], "--set seed=9 did not change the start"
        print("--set and --every agree with the full run")
        return 0
    run_sim(exe, good / f"{case}.txt", out)

    if case in ("ring_euler", "ring_semi_implicit_euler", "ring_ballistic", "ring_rk4"):
        p, dt = FLOW, 0.1

        def euler(x, v, spacing, vl, _):
            return x + v * dt, max(0.0, v + idm_acceleration(p, v, vl, spacing - p["l"], False) * dt)

        def semi_implicit(x, v, spacing, vl, _):
            v_new = max(0.0, v + idm_acceleration(p, v, vl, spacing - p["l"], False) * dt)
            return x + v_new * dt, v_new

        def ballistic(x, v, spacing, vl, _):
            a = idm_acceleration(p, v, vl, spacing - p["l"], False)
            if v + a * dt < 0.0:
                return x - v * v / (2.0 * a), 0.0
            return x + v * dt + (0.5 * dt * dt) * a, v + a * dt

        advance = {"ring_euler": per_vehicle("ring", 260.0, euler),
                   "ring_semi_implicit_euler": per_vehicle("ring", 260.0, semi_implicit),
                   "ring_ballistic": per_vehicle("ring", 260.0, ballistic),
                   "ring_rk4": rk4_advance(p, 260.0, dt)}[case]
        check_trace(read_trace(out), dt, 200, advance, exact_x=case in ("ring_euler", "ring_semi_implicit_euler"))
    elif case == "ring_bom":
        p, dt = FLOW, 0.1
        check_trace(read_trace(out), dt, 20, per_vehicle("ring", 100.0, lambda x, v, s, vl, _: (
            x + v * dt, max(0.0, v + idm_acceleration(p, v, vl, s - p["l"], False) * dt))),
            [("car_a", 71.25, 0.0), ("car_b", 40.0, 5.5)])
    elif case in ("ring_sumo", "ring_sumo_libm"):
        p, dt = FLOW, 0.1

        def step(x, v, spacing, vl, v_traced):
            # x' = x + v' dt with the traced v' (so a last-bit difference in v' stays in v').
            return x + v_traced * dt, sumo_speed(p, v, vl, spacing - p["l"], dt, 0.025, 9.0, 55.55)

        initial = [("car_a", 71.25, 0.0), ("car_b", 40.0, 5.5), ("car_c", 10.5, 3.0)]
        # libm_power = true: traad calls pow as SUMO and this script do, so v' is the same bits.
        check_trace(read_trace(out), dt, 300, per_vehicle("ring", 100.0, step), initial,
                    tol=0.0 if case == "ring_sumo_libm" else 1e-12)
    elif case in ("ring_sumo_names", "ring_krauss_names"):
        # The scenario in SUMO's names (sumo = true, vType.*, lane.speed) is the same run.
        same = work / f"{case}_reference.csv"
        run_sim(exe, good / f"{case.replace('_names', '')}.txt", same)
        assert out.read_bytes() == same.read_bytes(), f"{case} differs from {same.name}"
        print(f"{case}: the same trace as {case.replace('_names', '')}.txt")
    elif case == "lane":
        p, dt = TREIBER, 0.05

        def step(x, v, spacing, vl, _):
            return x + v * dt, max(0.0, v + idm_acceleration(p, v, vl, spacing - p["l"], True) * dt)

        initial = [("lead", 100.0, 20.0), ("mid", 60.0, 25.0), ("last", 20.0, 30.0)]
        check_trace(read_trace(out), dt, 100, per_vehicle("lane", 0.0, step), initial)
    elif case == "figure_eight_summary":
        with open(out, newline="") as f:
            rows = dict(list(csv.reader(f))[1:])
        assert int(rows["vehicles"]) == 14 and int(rows["steps"]) == 1500, rows
        assert rows["t_end"] == "150", rows
        assert float(rows["min_gap"]) > 0.0
        assert 3.0 < float(rows["final_mean_speed"]) < 8.0, rows
        print("summary:", rows)
    else:
        print("unknown case", case)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
