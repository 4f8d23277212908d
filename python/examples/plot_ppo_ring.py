#!/usr/bin/python3
"""Draws docs/img/python_ppo_ring.png: the learning curve of python/examples/ppo_ring.py (mean
return of the episodes that ended in each iteration) from <out>/ring_ppo_torch.curve.csv.

    /usr/bin/python3 python/examples/plot_ppo_ring.py [--out out/python_ppo]
"""
import argparse
import csv
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

ap = argparse.ArgumentParser()
ap.add_argument("--out", default="out/python_ppo")
args = ap.parse_args()
with open(os.path.join(args.out, "ring_ppo_torch.curve.csv")) as f:
    rows = list(csv.DictReader(f))
fig, ax = plt.subplots(figsize=(6, 3.6))
ax.plot([int(r["env_steps"]) for r in rows], [float(r["mean_return"]) for r in rows], marker=".")
ax.set_xlabel("environment steps")
ax.set_ylabel("mean episode return")
ax.set_title("CleanRL-style PPO (PyTorch) on traad.RingVectorEnv, B = 20")
fig.tight_layout()
path = os.path.join(ROOT, "docs", "img", "python_ppo_ring.png")
fig.savefig(path, dpi=110)
print(f"wrote {path}")
