"""PPO with the Dynamic Graph Network, in PyTorch, on limbs' vector environment.

A single-file, read-top-to-bottom trainer in the style of CleanRL's ppo_continuous_action.py,
with the paper's (and `limbs train`'s) hyper-parameters: RMSProp 3e-4 (held constant by
default; `--anneal-lr` decays it linearly to 0 over the run, as `limbs train`'s default
`ppo.lr_decay` does: over a 2M-step run that stops the DGN at the lying-down level,
docs/calibration.md experiment 7), gamma 0.995, GAE lambda 0.95, 2048 env steps per update (16 arenas x 128 steps), 4 epochs of
32 minibatches of whole env steps, clip 0.2 (value clipped too), entropy 0.01, each
parameter tensor's gradient norm clipped to 0.5, per-limb advantages, observations
normalised by running statistics (clipped at 10) and per-limb rewards scaled by the running
std of their discounted return. One network is shared by every limb; each limb sends a
32-float message to its parent (leaves to root), as limbs' `dgn` method does.

    pip install ./python torch
    python python/examples/ppo_dgn_torch.py --total-timesteps 2000000 --out runs/torch-dgn

It prints one line per update (env steps, steps/s, mean normalised score of the episodes
finished in that update: for stand-up the mean top height in limb lengths; random actions
score about 0.53) and writes them to `<out>/metrics.csv`, then a deterministic evaluation.
Needs torch (an optional extra: `pip install limbs-arena[torch]`).
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import time

import numpy as np
import torch
from torch import nn

import limbs

HALF_LN_2PI = 0.5 * math.log(2 * math.pi)


def parse_args():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scenario", default="standup")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--total-timesteps", type=int, default=2_000_000)
    p.add_argument("--num-envs", type=int, default=16)
    p.add_argument("--num-steps", type=int, default=128, help="steps per arena per update")
    p.add_argument("--threads", type=int, default=2, help="threads stepping the arenas")
    p.add_argument("--torch-threads", type=int, default=1, help="torch's intra-op threads (its products here are small)")
    p.add_argument("--lr", type=float, default=3e-4)
    p.add_argument("--anneal-lr", action=argparse.BooleanOptionalAction, default=False,
                   help="decay the learning rate linearly to 0 over the run (limbs train's "
                        "ppo.lr_decay); off by default: see docs/calibration.md experiment 7")
    p.add_argument("--gamma", type=float, default=0.995)
    p.add_argument("--gae-lambda", type=float, default=0.95)
    p.add_argument("--update-epochs", type=int, default=4)
    p.add_argument("--num-minibatches", type=int, default=32)
    p.add_argument("--clip-coef", type=float, default=0.2)
    p.add_argument("--ent-coef", type=float, default=0.01)
    p.add_argument("--vf-coef", type=float, default=0.5)
    p.add_argument("--max-grad-norm", type=float, default=0.5)
    p.add_argument("--eval-episodes", type=int, default=8)
    p.add_argument("--out", default="runs/torch-dgn")
    return p.parse_args()


class RunningMeanStd:
    """Running mean and variance (Chan et al.'s parallel update), float64."""

    def __init__(self, shape):
        self.mean, self.var, self.count = np.zeros(shape), np.ones(shape), 1e-4

    def update(self, x):
        bm, bv, bc = x.mean(0), x.var(0), x.shape[0]
        d, tot = bm - self.mean, self.count + bc
        self.mean = self.mean + d * bc / tot
        self.var = (self.var * self.count + bv * bc + d**2 * self.count * bc / tot) / tot
        self.count = tot


class DGN(nn.Module):
    """One MLP shared by every limb: (obs, summed child messages) -> (torque means, link
    and unlink logits, value, message to the parent)."""

    def __init__(self, obs_dim=limbs.OBS_DIM, hidden=64, layers=4, message_dim=32):
        super().__init__()
        dims = [obs_dim + message_dim] + [hidden] * (layers - 1) + [6 + message_dim]
        self.layers = nn.ModuleList(nn.Linear(a, b) for a, b in zip(dims[:-1], dims[1:]))
        with torch.no_grad():  # a near-constant initial policy: small heads, unlink rarely
            self.layers[-1].weight[:6] *= 0.1
            self.layers[-1].bias[:6] = torch.tensor([0.0, 0.0, 0.0, 0.0, -3.0, 0.0])
            self.layers[-1].bias[6:] = 0.0  # messages start unbiased, as limbs' DGN does
        self.log_std = nn.Parameter(torch.full((3,), -0.5))
        self.m = message_dim

    def mlp(self, x):
        for k, layer in enumerate(self.layers):
            x = layer(x)
            if k < len(self.layers) - 1:
                x = torch.relu(x)
        return x

    def forward(self, obs, parents):
        """``obs`` (rows, 104) normalised; ``parents`` (rows,) numpy, global row indices or
        -1. Evaluates level by level from the deepest limbs up, every tree at once."""
        levels, parent_pos, inverse = level_plan(parents)
        outs, incoming = [None] * len(levels), None
        for d in reversed(range(len(levels))):
            x = obs[levels[d]]
            msg = incoming if incoming is not None else x.new_zeros(len(levels[d]), self.m)
            y = self.mlp(torch.cat([x, msg], 1))
            if d > 0:
                incoming = x.new_zeros(len(levels[d - 1]), self.m).index_add(0, parent_pos[d], y[:, 6:])
            outs[d] = y[:, :6]
        return torch.cat(outs)[inverse]


def level_plan(parents):
    """Rows by depth (roots first), each row's parent's position in the level above, and the
    permutation back to row order."""
    n = len(parents)
    depth = np.zeros(n, dtype=np.int64)
    for _ in range(n):
        new = np.where(parents >= 0, depth[np.maximum(parents, 0)] + 1, 0)
        if np.array_equal(new, depth):
            break
        depth = new
    levels, pos = [], np.zeros(n, dtype=np.int64)
    for d in range(depth.max() + 1 if n else 0):
        rows = np.nonzero(depth == d)[0]
        pos[rows] = np.arange(len(rows))
        levels.append(rows)
    parent_pos = [None] + [torch.from_numpy(pos[parents[rows]]) for rows in levels[1:]]
    inverse = np.empty(n, dtype=np.int64)
    inverse[np.concatenate(levels)] = np.arange(n)
    return [torch.from_numpy(r) for r in levels], parent_pos, torch.from_numpy(inverse)


def global_parents(parents):
    """(E, N) per-arena parents -> (E*N,) row indices."""
    e, n = parents.shape
    base = (np.arange(e) * n)[:, None]
    return np.where(parents >= 0, parents + base, -1).reshape(-1)


def log_prob_entropy(out, log_std, torque, link, unlink):
    mean, link_l, unlink_l = out[:, :3], out[:, 3], out[:, 4]
    z = (torque - mean) / log_std.exp()
    bern = lambda logit, a: a * logit - nn.functional.softplus(logit)
    lp = (-0.5 * z**2 - log_std - HALF_LN_2PI).sum(1) + bern(link_l, link) + bern(unlink_l, unlink)
    ent_b = lambda logit: nn.functional.softplus(logit) - torch.sigmoid(logit) * logit
    ent = (log_std + 0.5 + HALF_LN_2PI).sum() + ent_b(link_l) + ent_b(unlink_l)
    return lp, ent


def sample(out, log_std):
    mean = out[:, :3]
    torque = mean + log_std.exp() * torch.randn_like(mean)
    link = torch.bernoulli(torch.sigmoid(out[:, 3]))
    unlink = torch.bernoulli(torch.sigmoid(out[:, 4]))
    return torque, link, unlink


def to_env_actions(torque, link, unlink, e, n):
    a = torch.cat([torque, (link * 2 - 1)[:, None], (unlink * 2 - 1)[:, None]], 1)
    return a.numpy().reshape(e, n, 5)


def evaluate(net, obs_rms, scenario, episodes, seed):
    """Mean normalised score of deterministic episodes (torque means, logits > 0)."""
    env = limbs.LimbsEnv(scenario)
    scores = []
    for k in range(episodes):
        obs, _ = env.reset(seed=seed + k)
        done = False
        while not done:
            x = normalize(obs["limbs"], obs_rms)
            with torch.no_grad():
                out = net(torch.from_numpy(x), obs["parents"])
            a = torch.cat([out[:, :3], torch.where(out[:, 3:5] > 0, 1.0, -1.0)], 1).numpy()
            obs, _, term, trunc, _ = env.step(a)
            done = term or trunc
        scores.append(env.episode_stats()["normalized_score"])
    env.close()
    return float(np.mean(scores)), float(np.std(scores))


def normalize(x, rms):
    return np.clip((x - rms.mean) / np.sqrt(rms.var + 1e-8), -10, 10).astype(np.float32)


def main():
    args = parse_args()
    torch.manual_seed(args.seed)
    torch.set_num_threads(args.torch_threads)
    rng = np.random.default_rng(args.seed)
    os.makedirs(args.out, exist_ok=True)

    envs = limbs.LimbsVectorEnv(num_envs=args.num_envs, scenario=args.scenario,
                                threads=args.threads, autoreset_mode="same_step")
    E, N, T = args.num_envs, envs.num_limbs, args.num_steps
    net = DGN()
    opt = torch.optim.RMSprop(net.parameters(), lr=args.lr, alpha=0.99, eps=1e-5)
    obs_rms = RunningMeanStd(limbs.OBS_DIM)
    ret_rms, ret_acc = RunningMeanStd(()), np.zeros((E, N))

    # Rollout storage: T steps x E arenas x N limbs.
    obs_buf = np.zeros((T, E, N, limbs.OBS_DIM), np.float32)
    par_buf = np.zeros((T, E, N), np.int64)
    torque_buf = np.zeros((T, E * N, 3), np.float32)
    link_buf, unlink_buf = np.zeros((T, E * N), np.float32), np.zeros((T, E * N), np.float32)
    logp_buf, val_buf = np.zeros((T, E * N), np.float32), np.zeros((T, E * N), np.float32)
    rew_buf, done_buf = np.zeros((T, E * N), np.float32), np.zeros((T, E * N), np.float32)

    obs, _ = envs.reset(seed=args.seed)
    num_updates = args.total_timesteps // (E * T)
    writer = csv.writer(open(os.path.join(args.out, "metrics.csv"), "w", newline=""))
    writer.writerow(["global_step", "seconds", "sps", "episodic_normalized_score", "episodes",
                     "collect_s", "update_s"])
    start, global_step = time.time(), 0
    for update in range(1, num_updates + 1):
        if args.anneal_lr:
            for g in opt.param_groups:
                g["lr"] = args.lr * (1.0 - (update - 1) / num_updates)
        # ---- collect ----
        t_collect = time.time()
        for t in range(T):
            obs_rms.update(obs["limbs"].reshape(-1, limbs.OBS_DIM))
            x = normalize(obs["limbs"], obs_rms)
            parents = obs["parents"]
            with torch.no_grad():
                out = net(torch.from_numpy(x.reshape(-1, limbs.OBS_DIM)), global_parents(parents))
                torque, link, unlink = sample(out, net.log_std)
                lp, _ = log_prob_entropy(out, net.log_std, torque, link, unlink)
            obs_buf[t], par_buf[t] = x, parents
            torque_buf[t], link_buf[t], unlink_buf[t] = torque.numpy(), link.numpy(), unlink.numpy()
            logp_buf[t], val_buf[t] = lp.numpy(), out[:, 5].numpy()
            obs, _, term, trunc, info = envs.step(to_env_actions(torque, link, unlink, E, N))
            global_step += E
            r = info["rewards"].astype(np.float64)
            ended = term | trunc
            # Reward scaling: divide by the running std of the discounted per-limb return
            # (clipped at 10, as limbs' trainer and baselines' VecNormalize do).
            ret_acc = ret_acc * args.gamma + r
            ret_rms.update(ret_acc.reshape(-1))
            ret_acc[ended] = 0.0
            r = np.clip(r / np.sqrt(ret_rms.var + 1e-8), -10.0, 10.0)
            # Time limits bootstrap from the value of the final observation.
            if trunc.any():
                fin = info["final_obs"]
                ks = np.flatnonzero(trunc)
                fo = np.stack([fin[k]["limbs"] for k in ks])
                fp = np.stack([fin[k]["parents"] for k in ks])
                with torch.no_grad():
                    v = net(torch.from_numpy(normalize(fo, obs_rms).reshape(-1, limbs.OBS_DIM)),
                            global_parents(fp))[:, 5].numpy().reshape(len(ks), N)
                r[ks] += args.gamma * v
            rew_buf[t] = r.reshape(-1)
            done_buf[t] = np.repeat(ended, N).astype(np.float32)
        with torch.no_grad():
            x = normalize(obs["limbs"], obs_rms)
            next_value = net(torch.from_numpy(x.reshape(-1, limbs.OBS_DIM)),
                             global_parents(obs["parents"]))[:, 5].numpy()
        # ---- GAE, per limb ----
        adv = np.zeros_like(rew_buf)
        last = np.zeros(E * N, np.float32)
        for t in reversed(range(T)):
            nv = next_value if t == T - 1 else val_buf[t + 1]
            nonterminal = 1.0 - done_buf[t]
            delta = rew_buf[t] + args.gamma * nv * nonterminal - val_buf[t]
            last = delta + args.gamma * args.gae_lambda * nonterminal * last
            adv[t] = last
        returns = adv + val_buf
        adv_n = (adv - adv.mean()) / (adv.std() + 1e-8)
        # ---- optimise: minibatches of whole env steps ----
        t_update = time.time()
        steps = T * E
        mb_steps = steps // args.num_minibatches
        flat = lambda a, *s: a.reshape(steps, N, *s)
        b_obs, b_par = obs_buf.reshape(steps, N, -1), par_buf.reshape(steps, N)
        b_torque, b_link, b_unlink = flat(torque_buf, 3), flat(link_buf), flat(unlink_buf)
        b_logp, b_val, b_adv, b_ret = flat(logp_buf), flat(val_buf), flat(adv_n), flat(returns)
        for _ in range(args.update_epochs):
            order = rng.permutation(steps)
            for k in range(0, steps, mb_steps):
                mb = order[k : k + mb_steps]
                t_ = lambda a: torch.from_numpy(np.ascontiguousarray(a[mb]).reshape(len(mb) * N, *a.shape[2:]))
                out = net(t_(b_obs), global_parents(b_par[mb]))
                lp, ent = log_prob_entropy(out, net.log_std, t_(b_torque), t_(b_link), t_(b_unlink))
                ratio = (lp - t_(b_logp)).exp()
                a = t_(b_adv)
                c = args.clip_coef
                pg = -torch.min(ratio * a, ratio.clamp(1 - c, 1 + c) * a).mean()
                v, old, ret = out[:, 5], t_(b_val), t_(b_ret)
                v_clip = old + (v - old).clamp(-c, c)
                v_loss = 0.5 * torch.max((v - ret) ** 2, (v_clip - ret) ** 2).mean()
                loss = pg + args.vf_coef * v_loss - args.ent_coef * ent.mean()
                opt.zero_grad()
                loss.backward()
                for p in net.parameters():  # per tensor, as limbs' trainer clips
                    nn.utils.clip_grad_norm_([p], args.max_grad_norm)
                opt.step()
        # ---- log ----
        t_end = time.time()
        eps = envs.finished_episodes()
        score = np.mean([e["normalized_score"] for e in eps]) if eps else float("nan")
        sps = global_step / (time.time() - start)
        writer.writerow([global_step, round(time.time() - start, 1), round(sps), score, len(eps),
                         round(t_update - t_collect, 3), round(t_end - t_update, 3)])
        print(f"update {update}/{num_updates}  step {global_step}  {sps:.0f} SPS "
              f"(collect {t_update - t_collect:.2f} s, update {t_end - t_update:.2f} s)  "
              f"episodic normalised score {score:.3f} ({len(eps)} episodes)", flush=True)
    mean, std = evaluate(net, obs_rms, args.scenario, args.eval_episodes, 10_000)
    elapsed = time.time() - start
    print(f"done: {global_step} env steps in {elapsed:.0f} s; deterministic evaluation over "
          f"{args.eval_episodes} episodes: normalised score {mean:.3f} +- {std:.3f}")
    with open(os.path.join(args.out, "result.txt"), "w") as f:
        f.write(f"env_steps {global_step}\nseconds {elapsed:.0f}\neval_normalized_mean {mean:.4f}\neval_normalized_std {std:.4f}\n")
    torch.save({"model": net.state_dict(), "obs_mean": obs_rms.mean, "obs_var": obs_rms.var},
               os.path.join(args.out, "model.pt"))


if __name__ == "__main__":
    main()
