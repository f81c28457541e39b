#!/usr/bin/env python3
"""Environment steps per second of the Python package, at both levels (needs the wheel
installed: see README, From Python).

    python3 tools/bench_env.py [--seconds 3] [--vec 1,4,16]

Slalom-v0 (upper level, 30 Hz steps) alone and vectorised (N runs stepped in one call, in
parallel over the cores), and Balance-v0 (lower level, 10 control ticks a step). Zero actions
(a straight run), reset as episodes end; prints steps per second and simulated seconds per
wall second.
"""
import argparse
import time

import gymnasium as gym
import numpy as np

import skibot  # noqa: F401  (registers the environments)


def single(name, seconds, sim_dt):
    env = gym.make(name)
    env.reset(seed=1)
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        _, _, term, trunc, _ = env.step(zero)
        n += 1
        if term or trunc:
            env.reset()
    wall = time.perf_counter() - t0
    print(f"{name}: {n / wall:,.0f} steps/s, {n * sim_dt / wall:,.0f} x real time")


def vectorised(num, seconds):
    env = gym.make_vec("skibot/Slalom-v0", num_envs=num, vectorization_mode="vector_entry_point")
    env.reset(seed=1)
    zero = np.zeros((num, 2))
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        env.step(zero)
        n += num
    wall = time.perf_counter() - t0
    print(f"skibot/Slalom-v0 x{num} (vector): {n / wall:,.0f} steps/s, {n / 30.0 / wall:,.0f} x real time")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=3.0)
    ap.add_argument("--vec", default="1,4,16")
    a = ap.parse_args()
    single("skibot/Slalom-v0", a.seconds, 1 / 30)
    for k in a.vec.split(","):
        vectorised(int(k), a.seconds)
    single("skibot/Balance-v0", a.seconds, 0.01)


if __name__ == "__main__":
    main()
