#!/usr/bin/python3
"""The scaling model of docs/mpi.md: one PPO iteration on K ranks, from measured costs.

    bench/mpi/scaling_model.py [--alpha S] [--beta S_PER_BYTE] [--r S] [--p S] [--c S] [--mb S] [--copy S]

    T(K) = r·N/K                                   rollout (each rank its B/K environments)
         + G(K)                                    rollout gather: 10 MPI_Allgatherv of b·N bytes in all
         + p·N·s(K)                                batch preparation (s = 1: every rank the whole batch, today;
                                                   s = 1/K: split by columns, the design's next step)
         + M·(mb + copy·n + c·n/K + A(K))          M = E·⌈N/n⌉ minibatches: Adam + clip (mb), the minibatch
                                                   copied on every rank (copy·n), the gradient of this rank's
                                                   n/K samples (c·n/K), the allreduce A(K)
    A(K) = 2⌈log₂K⌉α + 2β·m·(K−1)/K                reduce-scatter + allgather (Rabenseifner) of m bytes
    G(K) = 10⌈log₂K⌉α + β·b·N·(K−1)/K

with m = 8·(P + V + 4) bytes (the FLOW preset's networks on the ring: 36 408), b = 130 bytes per
sample (ring, O = 3). Defaults: this machine's measurements (docs/mpi.md) and its shared-memory
α, β. Prints strong scaling (B = 1024 environments, N = 3 072 000, n = N/15) and weak scaling (20
environments per rank, N = 60 000 K, n = 4096 K), E = 10, for K = 1 … 1024.
"""
import argparse
import math


def iteration(K, N, n, a):
    M = 10 * math.ceil(N / n)
    lg = math.ceil(math.log2(K)) if K > 1 else 0
    allreduce = 0.0 if K == 1 else 2 * lg * a.alpha + 2 * a.beta * a.m * (K - 1) / K
    gather = 0.0 if K == 1 else 10 * lg * a.alpha + a.beta * a.b * N * (K - 1) / K
    prep = a.p * N * (1.0 if a.replicated else 1.0 / K)
    parts = {"rollout": a.r * N / K, "gather": gather, "prep": prep,
             "compute": M * (a.mb + a.copy * n + a.c * n / K), "allreduce": M * allreduce}
    return sum(parts.values()), parts


def table(title, problem, a):
    print(title)
    print(f"  {'K':>5} {'T (s)':>10} {'speed-up':>9} {'eff.':>6}  {'rollout':>8} {'gather':>8} {'prep':>8} {'compute':>8} {'allred.':>8}")
    base = None
    for K in (1, 2, 4, 8, 16, 64, 256, 1024):
        N, n = problem(K)
        t, parts = iteration(K, N, n, a)
        if base is None:
            base = (t, N)
        # Strong scaling: speed-up T(1)/T(K); weak: the work grows with K, so K·T(1)/T(K) per unit of work.
        s = base[0] / t * (N / base[1])
        print(f"  {K:>5} {t:10.3f} {s:9.1f} {s / K:6.2f}  " + " ".join(f"{parts[k]:8.3f}" for k in
                                                                    ("rollout", "gather", "prep", "compute", "allreduce")))


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--alpha", type=float, default=0.59e-6, help="allreduce latency per step, s")
    p.add_argument("--beta", type=float, default=0.264e-9, help="inverse bandwidth, s per byte")
    p.add_argument("--r", type=float, default=21.5e-6, help="rollout per sample (environment step, policy, warm-up), s")
    p.add_argument("--p", type=float, default=17e-6, help="batch preparation per sample (critic values, GAE, log-probs), s")
    p.add_argument("--c", type=float, default=6.1e-6, help="minibatch gradient per sample (both networks), s")
    p.add_argument("--mb", type=float, default=15e-6, help="per minibatch on every rank: Adam step of both networks, s")
    p.add_argument("--copy", type=float, default=11e-9, help="per sample of a minibatch copied on every rank, s (estimate)")
    p.add_argument("--m", type=float, default=36408, help="allreduce message, bytes")
    p.add_argument("--b", type=float, default=130, help="rollout bytes per sample")
    a = p.parse_args()
    for replicated in (True, False):
        a.replicated = replicated
        how = "replicated batch preparation (as built)" if replicated else "batch preparation split by columns (next step)"
        print(f"alpha = {a.alpha:.2e} s, beta = {a.beta:.2e} s/byte; {how}")
        table("strong scaling: B = 1024 environments, N = 3 072 000 samples, minibatch N/15", lambda K: (3_072_000, 204_800), a)
        table("weak scaling: 20 environments per rank, N = 60 000 K, minibatch 4096 K", lambda K: (60_000 * K, 4096 * K), a)
        print()


if __name__ == "__main__":
    main()
