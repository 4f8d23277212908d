#!/usr/bin/python3
"""Prints a traad-evaluate JSON summary (stdin or a file) as a short table: the controlled
vehicle against the IDM-only baseline on the same episodes.

    traad-evaluate --env ring --gate 0 --policy examples/policies/ring_ppo.policy.txt | examples/show_evaluation.py
"""
import json
import sys


def main():
    d = json.load(open(sys.argv[1]) if len(sys.argv) > 1 else sys.stdin)
    print(f"{d['policy']} on {d['env']} ({d['safety']}), {d['episodes']} held-out episodes")
    print(f"  {'':32}{'IDM only':>10}{'controlled':>12}")
    rows = [("mean speed (m/s)", "mean_speed", None),
            ("speed spread, std (m/s)", "speed_std", "speed_std_reduction"),
            ("fuel (gallons per vehicle-km)", "fuel_per_km", "fuel_reduction"),
            ("last 50 s mean speed (m/s)", "last_50s_mean_speed", None)]
    for label, key, reduction in rows:
        line = f"  {label:32}{d[key + '_idm']:10.4f}{d[key]:12.4f}"
        if reduction:
            line += f"  ({-100 * d[reduction]:+.1f} %)"
        print(line)
    print(f"  {'episodes with a collision':32}{d['collisions_idm']:10d}{d['collisions']:12d}")


if __name__ == "__main__":
    main()
