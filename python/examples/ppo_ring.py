#!/usr/bin/python3
"""CleanRL-style PPO in PyTorch on traad's vector ring, from Python.

One file in the manner of CleanRL's ppo_continuous_action.py (the same update: clipped
surrogate, clipped value loss off, advantage normalisation per minibatch, gradient-norm clip,
annealed learning rate), with the settings that solve FLOW's ring in traad's C++ learner
(docs/reproduction.md): B = 20 whole episodes of 3000 steps per iteration, γ = 0.999, λ = 1,
10 epochs of minibatches of 4096, FLOW-sized tanh networks [32, 32, 32], log σ = −1 at start,
observations normalised (statistics of all earlier rollouts, frozen during a rollout and its
update) and rewards scaled as gymnasium's NormalizeObservation / NormalizeReward do. The environment is `traad.RingVectorEnv(reward="desired_velocity",
gate=0.0)`: desired_velocity at each ring's equilibrium speed under the paper's gate.

    PYTHONPATH=build/release/python /usr/bin/python3 python/examples/ppo_ring.py \
        --out out/python_ppo --evaluate build/release/tools/traad-evaluate

writes <out>/ring_ppo_torch.curve.csv (iteration, environment steps, mean return of the
episodes that ended, steps per second), <out>/ring_ppo_torch.policy.txt (the mean network,
log σ and the observation normaliser in traad's policy-file format, include/traad/rl/policy_file.hpp,
so every C++ tool reads it) and, with --evaluate, runs traad-evaluate on it (10 held-out episodes
against IDM only) into <out>/ring_ppo_torch.json, the same JSON as the C++ learners' policies.
Needs python3-torch (`scripts/install-deps.sh --bench`).
"""
import argparse
import copy
import csv
import os
import subprocess
import time

import numpy as np
import torch
from torch import nn

import traad


class RunningMeanStd:
    """Running mean and variance over batches (Chan et al.'s parallel update), as gymnasium's."""

    def __init__(self, shape=()):
        self.mean = np.zeros(shape)
        self.var = np.ones(shape)
        self.count = 1e-4

    def update(self, batch):
        batch = np.asarray(batch, dtype=np.float64)
        b_mean, b_var, b_count = batch.mean(axis=0), batch.var(axis=0), batch.shape[0]
        delta = b_mean - self.mean
        total = self.count + b_count
        self.mean = self.mean + delta * b_count / total
        self.var = (self.var * self.count + b_var * b_count + delta ** 2 * self.count * b_count / total) / total
        self.count = total


def normalise(obs, stats, clip=10.0):
    """traad's ObservationNormalizer: clip((o − μ)/√(σ² + 1e-8), ±10)."""
    return np.clip((obs - stats.mean) / np.sqrt(stats.var + 1e-8), -clip, clip)


def mlp(sizes, last_std):
    layers = []
    for k in range(len(sizes) - 1):
        linear = nn.Linear(sizes[k], sizes[k + 1])
        nn.init.orthogonal_(linear.weight, last_std if k == len(sizes) - 2 else np.sqrt(2))
        nn.init.zeros_(linear.bias)
        layers.append(linear)
        if k < len(sizes) - 2:
            layers.append(nn.Tanh())
    return nn.Sequential(*layers)


class Agent(nn.Module):
    def __init__(self, observations, hidden, log_std):
        super().__init__()
        self.actor = mlp([observations, *hidden, 1], 0.01)
        self.critic = mlp([observations, *hidden, 1], 1.0)
        self.log_std = nn.Parameter(torch.full((1,), float(log_std)))

    def distribution(self, obs):
        return torch.distributions.Normal(self.actor(obs), self.log_std.exp())


def save_policy(path, agent, obs_stats):
    """traad's policy file: widths, then per layer W (column-major) and b, then log σ; the normaliser."""
    linears = [m for m in agent.actor if isinstance(m, nn.Linear)]
    sizes = [linears[0].in_features] + [m.out_features for m in linears]
    params = []
    for m in linears:
        params += m.weight.detach().double().numpy().flatten(order="F").tolist()
        params += m.bias.detach().double().numpy().tolist()
    params += agent.log_std.detach().double().numpy().tolist()
    with open(path, "w") as f:
        f.write("traad-policy 1\n")
        f.write("sizes " + " ".join(str(n) for n in [len(sizes)] + sizes) + "\n")
        f.write(f"parameters {len(params)} " + " ".join(f"{p:.17g}" for p in params) + "\n")
        f.write(f"normalize 1 10 {obs_stats.count:.17g}\n")
        f.write("mean " + " ".join(f"{m:.17g}" for m in obs_stats.mean) + "\n")
        f.write("variance " + " ".join(f"{v:.17g}" for v in obs_stats.var) + "\n")
        f.write("end\n")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=2_400_000, help="environment steps (whole iterations)")
    ap.add_argument("--envs", type=int, default=20)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--lr", type=float, default=3e-4)
    ap.add_argument("--gamma", type=float, default=0.999)
    ap.add_argument("--lam", type=float, default=1.0)
    ap.add_argument("--epochs", type=int, default=10)
    ap.add_argument("--minibatch", type=int, default=4096)
    ap.add_argument("--clip", type=float, default=0.2)
    ap.add_argument("--vf-coef", type=float, default=0.5)
    ap.add_argument("--max-grad-norm", type=float, default=0.5)
    ap.add_argument("--log-std", type=float, default=-1.0)
    ap.add_argument("--out", default="out/python_ppo")
    ap.add_argument("--evaluate", help="path of traad-evaluate: evaluate the trained policy into <out>/…json")
    args = ap.parse_args()

    torch.manual_seed(args.seed)
    torch.set_num_threads(1)
    rng = np.random.default_rng(args.seed)
    envs = traad.RingVectorEnv(num_envs=args.envs, seed=args.seed, threads=args.threads,
                               reward="desired_velocity", gate=0.0)
    T = envs.core.horizon  # whole episodes per iteration: every segment ends at the horizon
    B, O = args.envs, envs.single_observation_space.shape[0]
    iterations = args.steps // (T * B)
    if iterations * T * B != args.steps:
        raise SystemExit(f"--steps {args.steps} is not a multiple of T·B = {T * B}")
    agent = Agent(O, (32, 32, 32), args.log_std).double()
    optimiser = torch.optim.Adam(agent.parameters(), lr=args.lr, eps=1e-5)
    obs_stats, ret_stats = RunningMeanStd((O,)), RunningMeanStd()
    discounted = np.zeros(B)

    obs_buf, raw_buf = np.zeros((T, B, O)), np.zeros((T, B, O))
    act_buf, logp_buf, rew_buf, val_buf, done_buf = (np.zeros((T, B)) for _ in range(5))
    os.makedirs(args.out, exist_ok=True)
    stem = os.path.join(args.out, "ring_ppo_torch")
    curve = open(stem + ".curve.csv", "w", newline="")
    writer = csv.writer(curve)
    writer.writerow(["iteration", "env_steps", "episodes", "mean_return", "steps_per_second"])
    raw, _ = envs.reset()
    raw = raw.copy()
    start = time.time()
    for it in range(1, iterations + 1):
        for group in optimiser.param_groups:  # annealed linearly to 0
            group["lr"] = args.lr * (1.0 - (it - 1) / iterations)
        used_stats = copy.deepcopy(obs_stats)  # frozen during the rollout and its update
        returns = []
        for t in range(T):
            raw_buf[t] = raw
            o = normalise(raw, used_stats)
            with torch.no_grad():
                ot = torch.from_numpy(o)
                dist = agent.distribution(ot)
                a = dist.sample()
                logp_buf[t] = dist.log_prob(a).sum(-1).numpy()
                val_buf[t] = agent.critic(ot).squeeze(-1).numpy()
            obs_buf[t], act_buf[t] = o, a.squeeze(-1).numpy()
            raw_next, r, terminated, truncated, info = envs.step(act_buf[t])
            # NormalizeReward: divide by the standard deviation of the discounted return.
            discounted = discounted * args.gamma + r
            ret_stats.update(discounted[:, None])
            rew_buf[t] = r / np.sqrt(ret_stats.var + 1e-8)
            ended = terminated | truncated
            done_buf[t] = ended
            discounted[ended] = 0.0
            if "episode" in info:
                returns += list(info["episode"]["r"][info["_episode"]])
            raw = raw_next.copy()
        # GAE(γ, λ) per environment; episodes end exactly at the segment's end (T = horizon).
        with torch.no_grad():
            next_value = agent.critic(torch.from_numpy(normalise(raw, used_stats))).squeeze(-1).numpy()
        adv = np.zeros((T, B))
        last = np.zeros(B)
        for t in reversed(range(T)):
            following = next_value if t == T - 1 else val_buf[t + 1]
            alive = 1.0 - done_buf[t]
            delta = rew_buf[t] + args.gamma * following * alive - val_buf[t]
            last = delta + args.gamma * args.lam * alive * last
            adv[t] = last
        ret = adv + val_buf

        b_obs = torch.from_numpy(obs_buf.reshape(T * B, O))
        b_act = torch.from_numpy(act_buf.reshape(-1, 1))
        b_logp, b_adv, b_ret = (torch.from_numpy(x.reshape(-1)) for x in (logp_buf, adv, ret))
        for _epoch in range(args.epochs):
            order = rng.permutation(T * B)
            for s in range(0, T * B, args.minibatch):
                idx = torch.from_numpy(order[s:s + args.minibatch])
                dist = agent.distribution(b_obs[idx])
                ratio = (dist.log_prob(b_act[idx]).sum(-1) - b_logp[idx]).exp()
                mb_adv = b_adv[idx]
                mb_adv = (mb_adv - mb_adv.mean()) / (mb_adv.std() + 1e-8)
                policy_loss = torch.max(-mb_adv * ratio,
                                        -mb_adv * ratio.clamp(1 - args.clip, 1 + args.clip)).mean()
                value_loss = 0.5 * ((agent.critic(b_obs[idx]).squeeze(-1) - b_ret[idx]) ** 2).mean()
                optimiser.zero_grad()
                (policy_loss + args.vf_coef * value_loss).backward()
                nn.utils.clip_grad_norm_(agent.parameters(), args.max_grad_norm)
                optimiser.step()
        obs_stats.update(raw_buf.reshape(T * B, O))  # for the next iteration's rollout
        steps = it * T * B
        rate = steps / (time.time() - start)
        mean_return = float(np.mean(returns)) if returns else float("nan")
        writer.writerow([it, steps, len(returns), f"{mean_return:.6f}", f"{rate:.1f}"])
        curve.flush()
        print(f"iteration {it}/{iterations}  steps {steps}  return {mean_return:.1f}  {rate:.0f} steps/s", flush=True)
    curve.close()
    save_policy(stem + ".policy.txt", agent, used_stats)  # the normaliser the final policy was trained with
    print(f"wrote {stem}.curve.csv and {stem}.policy.txt")
    if args.evaluate:
        with open(stem + ".json", "w") as f:
            subprocess.run([args.evaluate, "--env", "ring", "--gate", "0", "--policy", stem + ".policy.txt",
                            "--name", "ring_ppo_torch"], stdout=f, check=True)
        print(open(stem + ".json").read())


if __name__ == "__main__":
    main()
