#!/usr/bin/env python3
"""PyTorch baseline for the paper's runtime figure: the same IDM explicit-Euler ring step as
bench/step_jacobian.cpp, its Jacobian by torch.autograd.functional.jacobian, and the gradient
of the sum of final speeds through a T-step rollout by backward().

Usage: python3 bench/torch_idm.py <out.json> [--quick]
Writes Google-Benchmark-shaped JSON ({"context": …, "benchmarks": [{"name", "real_time",
"time_unit", "iterations"}]}) so bench/report.py reads it like the C++ results.
Run it with GLIBC_TUNABLES=glibc.malloc.hugetlb=1 (bench/run.sh does), which makes PyTorch
several times faster on these VMs, so the peer is measured at its best. One thread.
"""
import json
import math
import sys
import time

import torch

torch.set_num_threads(1)
torch.set_default_dtype(torch.float64)

# FLOW's highway IDM, as traad::IdmParameters<>::flow_highway().
V0, T, A, B, DELTA, S0, LENGTH = 30.0, 1.0, 1.0, 1.5, 4, 2.0, 5.0
DT = 0.1


def ring_step(q: torch.Tensor, ring_length: float) -> torch.Tensor:
    """One explicit-Euler IDM step on a ring; q = [x1 v1 … xN vN], vehicle 0 in front."""
    x, v = q[0::2], q[1::2]
    x_lead = torch.roll(x, 1)
    v_lead = torch.roll(v, 1)
    spacing = x_lead - x
    spacing = torch.cat([spacing[:1] + ring_length, spacing[1:]])
    gap = spacing - LENGTH
    s_star = S0 + v * T + v * (v - v_lead) / (2.0 * math.sqrt(A * B))
    acc = A * (1.0 - (v / V0) ** DELTA - (s_star / gap) ** 2)
    v_new = torch.clamp(v + acc * DT, min=0.0)
    x_new = x + v * DT
    return torch.stack([x_new, v_new], dim=1).reshape(-1)


def initial_state(n: int):
    ring_length = 260.0 / 22.0 * n
    x = torch.tensor([(n - 1 - i) * ring_length / n for i in range(n)])
    x[::7] += 0.5
    v = torch.full((n,), 4.0)
    q = torch.stack([x, v], dim=1).reshape(-1)
    for _ in range(200):  # into the wave, away from the uniform state
        q = ring_step(q, ring_length)
    return q, ring_length


def time_per_call(fn, budget_s: float, max_calls: int) -> tuple[float, int]:
    fn()  # warm-up (allocations, first-touch)
    calls, start = 0, time.perf_counter()
    while calls < max_calls and (calls == 0 or time.perf_counter() - start < budget_s):
        fn()
        calls += 1
    return (time.perf_counter() - start) / calls, calls


def main() -> None:
    out = sys.argv[1]
    quick = "--quick" in sys.argv
    budget = 0.3 if quick else 2.0
    results = []

    for n in (8, 64, 512, 4096):
        q, ring_length = initial_state(n)
        step = lambda z: ring_step(z, ring_length)  # noqa: E731
        per, calls = time_per_call(lambda: step(q), budget, 100000)
        results.append({"name": f"torch_forward/{n}", "real_time": per * 1e9, "time_unit": "ns", "iterations": calls})
        jac = lambda: torch.autograd.functional.jacobian(step, q, vectorize=True)  # noqa: E731
        if n <= 512 or not quick:
            per, calls = time_per_call(jac, budget, 10000)
            results.append({"name": f"torch_jacobian/{n}", "real_time": per * 1e9, "time_unit": "ns",
                            "iterations": calls})
            # The paper's figure: the total of I cold iterations, run while it fits the budget.
            for iterations in (1, 10, 100, 1000, 10000):
                if iterations * per > 4 * budget:
                    break
                start = time.perf_counter()
                for _ in range(iterations):
                    jac()
                total = time.perf_counter() - start
                results.append({"name": f"total/torch/{n}/{iterations}", "real_time": total * 1e3,
                                "time_unit": "ms", "iterations": 1})
        print(f"N = {n}: done", file=sys.stderr)

    for n in (512, 4096):
        q0, ring_length = initial_state(n)

        def forward_rollout(z):
            for _ in range(100):
                z = ring_step(z, ring_length)
            return z[1::2].sum()

        def backward_rollout():
            z = q0.clone().requires_grad_(True)
            forward_rollout(z).backward()
            return z.grad

        per, calls = time_per_call(lambda: forward_rollout(q0), budget, 1000)
        results.append({"name": f"torch_rollout_forward/{n}", "real_time": per * 1e9, "time_unit": "ns",
                        "iterations": calls})
        per, calls = time_per_call(backward_rollout, budget, 1000)
        results.append({"name": f"torch_rollout_gradient/{n}", "real_time": per * 1e9, "time_unit": "ns",
                        "iterations": calls})

    context = {"date": time.strftime("%Y-%m-%dT%H:%M:%S"), "torch": torch.__version__, "threads": 1}
    with open(out, "w") as f:
        json.dump({"context": context, "benchmarks": results}, f, indent=1)
    print(f"wrote {out}", file=sys.stderr)


if __name__ == "__main__":
    main()
