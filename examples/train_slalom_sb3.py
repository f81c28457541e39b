"""Train a Stable-Baselines3 policy on `skibot/Slalom-v0` and score it on held-out seeds.

    python3 examples/train_slalom_sb3.py                       # 300,000 steps, about 3 minutes
    python3 examples/train_slalom_sb3.py --timesteps 2048 --held-out 2   # the CI's small size

PPO (MlpPolicy) learns the upper level's task from what the upper level sees (the lower level's
report and perception, docs in `skibot.envs`): the curvature and stance height to command at
30 Hz. Training episodes start from seeds `--seed` to `--seed + envs - 1` and then draw theirs at
random (from 0 to 2^31, so a held-out seed is met with odds of about 1e-8); the policy is scored
deterministically on the held-out seeds `--first` on (1000 on), beside the same network before
training and the scenario's own navigation (`skibot.run`), on the same seeds. Prints one JSON
object: for each policy the mean return, gates passed and runs finished with every gate.
"""

import argparse
import json
import time

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env

import skibot  # noqa: F401  (registers skibot/Slalom-v0)


def score(policy, seeds):
    """Return, gates passed and finish of each held-out episode under `policy(obs) -> action`."""
    env = gym.make("skibot/Slalom-v0")
    out = []
    for seed in seeds:
        obs, _ = env.reset(seed=seed)
        total, done, info = 0.0, False, {}
        while not done:
            obs, r, term, trunc, info = env.step(policy(obs))
            total += r
            done = term or trunc
        out.append(
            {
                "seed": seed,
                "return": total,
                "gates_passed": info.get("gates_passed", 0),
                "outcome": info.get("outcome"),
            }
        )
    env.close()
    return out


def summary(runs, gates_total):
    return {
        "mean_return": float(np.mean([r["return"] for r in runs])),
        "mean_gates_passed": float(np.mean([r["gates_passed"] for r in runs])),
        "finished_all_gates": sum(
            r["outcome"] == "finished" and r["gates_passed"] == gates_total for r in runs
        ),
        "runs": len(runs),
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--timesteps", type=int, default=300_000, help="training steps (upper-level steps)")
    ap.add_argument("--envs", type=int, default=4, help="environments stepped together in training")
    ap.add_argument("--held-out", type=int, default=10, help="held-out seeds scored")
    ap.add_argument("--first", type=int, default=1000, help="first held-out seed")
    ap.add_argument("--gamma", type=float, default=0.99, help="PPO's discount a step (1/30 s)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the training (network, first episodes)")
    ap.add_argument("--log-std", type=float, default=0.0, help="the policy's initial log standard deviation")
    ap.add_argument("--ent-coef", type=float, default=0.0, help="PPO's entropy coefficient")
    a = ap.parse_args()
    if a.timesteps < 1 or a.envs < 1 or a.held_out < 1:
        ap.error("--timesteps, --envs and --held-out must be at least 1")
    torch.set_num_threads(1)
    seeds = list(range(a.first, a.first + a.held_out))

    venv = make_vec_env("skibot/Slalom-v0", n_envs=a.envs, seed=a.seed)
    n_steps = max(8, min(512, a.timesteps // a.envs))
    model = PPO(
        "MlpPolicy",
        venv,
        n_steps=n_steps,
        batch_size=min(256, n_steps * a.envs),
        gamma=a.gamma,
        ent_coef=a.ent_coef,
        policy_kwargs={"log_std_init": a.log_std},
        seed=a.seed,
        verbose=0,
        device="cpu",
    )

    def act(m):
        return lambda obs: m.predict(obs, deterministic=True)[0]

    before = score(act(model), seeds)
    t0 = time.perf_counter()
    model.learn(total_timesteps=a.timesteps)
    train_s = time.perf_counter() - t0
    after = score(act(model), seeds)
    venv.close()

    # the scenario's own navigation on the same seeds, for scale
    builtin = [skibot.run(seed=s, overrides={"optimal.enabled": False}) for s in seeds]
    gates_total = builtin[0]["gates_total"]
    nav = {
        "mean_gates_passed": float(np.mean([s["gates_passed"] for s in builtin])),
        "finished_all_gates": sum(
            s["outcome"] == "finished" and s["gates_passed"] == gates_total for s in builtin
        ),
        "runs": len(builtin),
    }
    print(
        json.dumps(
            {
                "timesteps": model.num_timesteps,
                "train_s": round(train_s, 1),
                "steps_per_s": round(model.num_timesteps / max(train_s, 1e-9)),
                "held_out_seeds": [seeds[0], seeds[-1]],
                "untrained": summary(before, gates_total),
                "trained": summary(after, gates_total),
                "builtin_navigation": nav,
            },
            indent=1,
        )
    )


if __name__ == "__main__":
    main()
