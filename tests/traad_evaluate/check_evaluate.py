#!/usr/bin/env python3
"""CTest checks of traad-evaluate (tools/traad_evaluate.cpp).

  check_evaluate.py good EXE OUT_DIR POLICY
      runs the FollowerStopper (U = 3 m/s) on 3 short ring episodes; the output must pass
      `python3 -m json.tool`, hold every key, finite values, reductions equal to
      1 - controlled/idm, the seeds EnvRandom::derive_seed(S, k) (recomputed here), the same
      text in the --json file (its directories created), and the same output on 2 threads.
      Then the same checks for the policy file POLICY (named after its stem) with --gate 0.
  check_evaluate.py bad EXE BAD_DIR
      runs every case of BAD_CASES (bad flags, values and policy files, the latter in BAD_DIR)
      and requires its exit status, a stderr matching its regex and no standard output.
"""

import json
import math
import os
import re
import subprocess
import sys

KEYS = [
    "env", "policy", "policy_file", "safety", "gate", "horizon", "start", "episodes", "seeds",
    "mean_speed", "mean_speed_idm", "speed_std", "speed_std_idm", "speed_std_reduction",
    "fuel_per_km", "fuel_per_km_idm", "fuel_reduction",
    "last_50s_mean_speed", "last_50s_mean_speed_idm", "collisions", "collisions_idm",
]
NUMBERS = [
    "mean_speed", "mean_speed_idm", "speed_std", "speed_std_idm", "speed_std_reduction",
    "fuel_per_km", "fuel_per_km_idm", "fuel_reduction", "last_50s_mean_speed", "last_50s_mean_speed_idm",
]
MASK = (1 << 64) - 1


def derive_seed(base, k):
    """EnvRandom::derive_seed (core/random.hpp): SplitMix64's output at base + (k + 1) gamma."""
    z = (base + (k + 1) * 0x9E3779B97F4A7C15) & MASK
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK
    return z ^ (z >> 31)


def fail(message):
    print("FAIL: " + message, file=sys.stderr)
    sys.exit(1)


def run(exe, args):
    return subprocess.run([exe] + args, capture_output=True, text=True, timeout=240)


def check_summary(text, episodes, seed):
    """The checks every successful output must pass; returns the parsed object."""
    tool = subprocess.run([sys.executable, "-m", "json.tool"], input=text, capture_output=True, text=True)
    if tool.returncode != 0:
        fail(f"python3 -m json.tool rejects the output: {tool.stderr}\n{text}")
    d = json.loads(text)
    missing = [k for k in KEYS if k not in d]
    if missing:
        fail(f"missing keys {missing}")
    for k in NUMBERS:
        if not isinstance(d[k], (int, float)) or not math.isfinite(d[k]):
            fail(f"{k} = {d[k]!r} is not a finite number")
    if d["episodes"] != episodes or d["seeds"] != [derive_seed(seed, k) for k in range(episodes)]:
        fail(f"episodes {d['episodes']}, seeds {d['seeds']}: expected derive_seed({seed}, 0..{episodes - 1})")
    for c in ("collisions", "collisions_idm"):
        if not isinstance(d[c], int) or not 0 <= d[c] <= episodes:
            fail(f"{c} = {d[c]!r}: expected a count of episodes in [0, {episodes}]")
    for reduction, a, b in (("speed_std_reduction", "speed_std", "speed_std_idm"),
                            ("fuel_reduction", "fuel_per_km", "fuel_per_km_idm")):
        expected = 1.0 - d[a] / d[b]
        if not math.isclose(d[reduction], expected, rel_tol=1e-12, abs_tol=1e-15):
            fail(f"{reduction} = {d[reduction]!r}, but 1 - {a}/{b} = {expected!r}")
    for k in ("mean_speed", "speed_std", "fuel_per_km", "last_50s_mean_speed"):
        if not (d[k] > 0 and d[k + "_idm"] > 0):
            fail(f"{k} = {d[k]}, {k}_idm = {d[k + '_idm']}: expected > 0")
    return d


def good(exe, out_dir, policy):
    json_path = os.path.join(out_dir, "nested", "dir", "ring_fs.json")
    if os.path.exists(json_path):
        os.remove(json_path)
    args = ["--env", "ring", "--follower-stopper", "3", "--horizon", "600", "--episodes", "3", "--seed", "12345"]
    p = run(exe, args + ["--json", json_path])
    if p.returncode != 0:
        fail(f"exit status {p.returncode}\nstderr: {p.stderr}")
    d = check_summary(p.stdout, 3, 12345)
    if d["env"] != "ring" or d["policy"] != "follower_stopper_U3" or d["policy_file"] is not None:
        fail(f"env/policy/policy_file = {d['env']!r}/{d['policy']!r}/{d['policy_file']!r}")
    if d["safety"] != "none" or d["gate"] is not None or d["horizon"] != 600 or d["start"] is not None:
        fail(f"safety/gate/horizon/start = {d['safety']!r}/{d['gate']!r}/{d['horizon']!r}/{d['start']!r}")
    with open(json_path) as f:
        if f.read() != p.stdout:
            fail(f"{json_path} differs from the standard output")
    p2 = run(exe, args + ["--threads", "2"])
    if p2.returncode != 0 or p2.stdout != p.stdout:
        fail(f"--threads 2 gives another output (status {p2.returncode}):\n{p2.stdout}\nvs\n{p.stdout}")
    print(p.stdout)

    # The figure-eight's start: FLOW's by default and with --start flow, half a spacing off the
    # crossing with --start half_spacing; the default is FLOW's (the same output), the other start
    # differs (the vehicles start elsewhere).
    eight = {}
    for start, extra in (("flow", []), ("half_spacing", ["--start", "half_spacing"]), ("flow_explicit", ["--start", "flow"])):
        p = run(exe, ["--env", "figure_eight", "--follower-stopper", "7", "--horizon", "300", "--episodes", "1"] + extra)
        if p.returncode != 0:
            fail(f"--env figure_eight {' '.join(extra)}: exit status {p.returncode}\nstderr: {p.stderr}")
        eight[start] = check_summary(p.stdout, 1, 1000000000)
        if eight[start]["start"] != start.removesuffix("_explicit"):
            fail(f"start = {eight[start]['start']!r}, expected {start.removesuffix('_explicit')!r}")
    if eight["flow_explicit"] != eight["flow"]:
        fail("--start flow differs from the default start")
    if eight["flow"]["mean_speed"] == eight["half_spacing"]["mean_speed"]:
        fail("--start half_spacing gives the same mean speed as the default start")

    p = run(exe, ["--env", "ring", "--policy", policy, "--gate", "0", "--horizon", "300", "--episodes", "2"])
    if p.returncode != 0:
        fail(f"--policy {policy}: exit status {p.returncode}\nstderr: {p.stderr}")
    d = check_summary(p.stdout, 2, 1000000000)
    stem = os.path.basename(policy)[: -len(".policy.txt")]
    if d["policy"] != stem or d["policy_file"] != policy or d["safety"] != "gate" or d["gate"] != 0:
        fail(f"policy/policy_file/safety/gate = {d['policy']!r}/{d['policy_file']!r}/{d['safety']!r}/{d['gate']!r}")
    print(p.stdout)


# name, arguments ({bad} is the folder of bad policy files), expected status, stderr regex
BAD_CASES = [
    ("unknown_option", "--env ring --follower-stopper 3 --fast", 2, r"unknown option '--fast'"),
    ("negative_u", "--env ring --follower-stopper -1", 2,
     r"--follower-stopper '-1': expected a finite desired speed U >= 0"),
    ("no_controller", "--env ring", 2, r"give exactly one controller"),
    ("two_controllers", "--env ring --follower-stopper 3 --policy {bad}/two_observations.policy.txt", 2,
     r"give exactly one controller"),
    ("no_env", "--follower-stopper 3", 2, r"--env is required"),
    ("unknown_env", "--env highway --follower-stopper 3", 2, r"--env 'highway': expected ring or figure_eight"),
    ("zero_episodes", "--env ring --follower-stopper 3 --episodes 0", 2,
     r"--episodes '0': expected a whole number of episodes >= 1"),
    ("fractional_horizon", "--env ring --follower-stopper 3 --horizon 2.5", 2,
     r"--horizon '2.5': expected a whole number of steps >= 1"),
    ("gate_not_a_number", "--env ring --follower-stopper 3 --gate soft", 2, r"--gate 'soft': expected a finite threshold"),
    ("missing_value", "--env ring --follower-stopper", 2, r"--follower-stopper needs a value"),
    ("unknown_start", "--env figure_eight --follower-stopper 3 --start zipper", 2,
     r"--start 'zipper': expected half_spacing or flow"),
    ("start_on_ring", "--env ring --follower-stopper 3 --start flow", 2, r"--start: only the figure-eight"),
    ("missing_policy", "--env ring --policy {bad}/no_such.policy.txt", 2, r"no_such\.policy\.txt: cannot open"),
    ("policy_parameters", "--env ring --policy {bad}/short_parameters.policy.txt", 2,
     r"short_parameters\.policy\.txt: .*line 3: the parameter count 4"),
    ("policy_observations", "--env ring --policy {bad}/two_observations.policy.txt", 2,
     r"two_observations\.policy\.txt: the policy observes 2 values, the ring environment gives 3"),
]


def bad(exe, bad_dir):
    failures = []
    for name, args, code, regex in BAD_CASES:
        argv = args.format(bad=bad_dir).split()
        p = run(exe, argv)
        if p.returncode != code:
            failures.append(f"{name}: traad-evaluate {args}: exit status {p.returncode}, expected {code}\n{p.stderr}")
        elif not re.search(regex, p.stderr):
            failures.append(f"{name}: traad-evaluate {args}: stderr does not match {regex!r}:\n{p.stderr}")
        elif p.stdout:
            failures.append(f"{name}: traad-evaluate {args}: unexpected output on stdout:\n{p.stdout}")
        else:
            print(f"{name}: status {p.returncode}: {p.stderr.splitlines()[0]}")
    if failures:
        fail("\n".join(failures))


if __name__ == "__main__":
    if len(sys.argv) == 5 and sys.argv[1] == "good":
        good(sys.argv[2], sys.argv[3], sys.argv[4])
    elif len(sys.argv) == 4 and sys.argv[1] == "bad":
        bad(sys.argv[2], sys.argv[3])
    else:
        fail("usage: check_evaluate.py good EXE OUT_DIR POLICY | bad EXE BAD_DIR")
