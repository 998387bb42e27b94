"""Stable-Baselines3 on limbs: a monolithic MLP policy (SB3's MultiInputPolicy over the
Dict observation) trained with PPO on the registered Gymnasium id. A baseline to compare
with the DGN (ppo_dgn_torch.py), not a reproduction of the paper.

    pip install ./python stable-baselines3
    python python/examples/sb3_ppo.py --timesteps 100000
"""

import argparse

import gymnasium as gym
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env

import limbs  # noqa: F401 — registers limbs/Standup-v0 and the other scenarios


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--env-id", default="limbs/Standup-v0")
    p.add_argument("--timesteps", type=int, default=100_000)
    p.add_argument("--n-envs", type=int, default=8)
    args = p.parse_args()
    venv = make_vec_env(args.env_id, n_envs=args.n_envs, seed=0)
    model = PPO("MultiInputPolicy", venv, n_steps=256, batch_size=256, gamma=0.995, verbose=1)
    model.learn(total_timesteps=args.timesteps)
    env = gym.make(args.env_id)
    obs, _ = env.reset(seed=1)
    done, ret = False, 0.0
    while not done:
        action, _ = model.predict(obs, deterministic=True)
        obs, r, term, trunc, _ = env.step(action)
        ret += r
        done = term or trunc
    print(f"deterministic episode: return {ret:.2f}, normalised score "
          f"{env.unwrapped.episode_stats()['normalized_score']:.3f}")


if __name__ == "__main__":
    main()
