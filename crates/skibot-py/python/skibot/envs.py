"""Gymnasium environments over skibot.

`skibot/Balance-v0` (below): the lower level's task.

`skibot/Slalom-v0`: the upper level's task (paper section 4). Each step is one upper-level step
(1/30 s of simulated time by default): the action is the desired path curvature and stance
height sent to the lower level, the observation what the upper level gets (the lower level's
report and perception, never the plant's truth):

| index | observation |
|---|---|
| 0-1 | inclination `theta`, ground inclination `psi`, rad |
| 2-3 | speed, m/s, and the path curvature the lower level reports, 1/m |
| 4-5 | stability index (eq. 16) and model ZMP deviation over `b_sr` |
| 6-7 | the inclination margins, rad |
| 8-10 | the tracked gate: bearing (rad), distance over perception's range, confidence |
| 11 | gates seen in the frame, over 4 |

Action in [-1, 1]^2: curvature `a0 * max_curvature` (0.15 1/m), stance height `0.30 + 0.04 a1` m.
Reward: metres gained down the fall line, +10 for each gate passed, -2 per step for each 0.1
of the true centre of pressure beyond 0.5 `b_sr` (the paper's half of the support), -50 for a
fall. Terminated on a fall, leaving the slope, a gate left behind unpassed, or the finish;
truncated at the scenario's duration. The reward reads the plant's truth (a training signal);
the observation does not.
"""

import math

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from . import Sim

MAX_CURVATURE = 0.15
OBS_BOUND = 1e3
STANCE = (0.30, 0.04)


class SlalomEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(self, scenario=None, preset=None, overrides=None, render_mode=None):
        overrides = dict(overrides or {})
        if render_mode == "rgb_array":
            # the renderer on, without keeping frames (the camera is rendered on demand)
            overrides.setdefault("render.keep_every", 1_000_000)
        self.sim = Sim(scenario=scenario, preset=preset, overrides=overrides)
        self.render_mode = render_mode
        self.observation_space = spaces.Box(-OBS_BOUND, OBS_BOUND, shape=(12,), dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self._range = 15.0
        self._x = 0.0
        self._passed = 0

    def _obs(self, o):
        lo = o["lower"]
        p = o["perception"]
        tg = p["target"]
        b = lo["b_sr"] if lo["b_sr"] > 0 else 1.0
        v = [
            lo["theta"], lo["psi"], lo["speed"], lo["curvature"], lo["stability_index"],
            lo["zmp_deviation"] / b, lo["margin"][0], lo["margin"][1], tg["bearing"],
            tg["distance"] / self._range, tg["confidence"], p["count"] / 4.0,
        ]
        return np.clip(np.nan_to_num(np.array(v, dtype=np.float32)), -OBS_BOUND, OBS_BOUND)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        if seed is None:
            seed = int(self.np_random.integers(0, 2**31 - 1))
        o = self.sim.reset(seed=seed)
        self._gates = self.sim.gates()
        tr = self.sim.truth()
        self._x, self._passed = tr["x"], 0
        return self._obs(o), {"t": self.sim.t}

    def step(self, action):
        a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        o = self.sim.step(float(a[0] * MAX_CURVATURE), float(STANCE[0] + STANCE[1] * a[1]))
        tr = self.sim.truth()
        reward = tr["x"] - self._x
        self._x = tr["x"]
        passed = self.sim.gates_passed
        reward += 10.0 * (passed - self._passed)
        self._passed = passed
        reward -= 20.0 * max(0.0, tr["cop_ratio"] - 0.5)
        outcome = self.sim.outcome
        behind = sum(1 for g in self._gates if g[0] < tr["x"] - 1.0)
        missed = behind > passed
        terminated = missed or outcome in ("finished", "fell", "missed_gate", "off_course", "diverged")
        truncated = outcome == "timeout"
        if outcome == "fell":
            reward -= 50.0
        info = {"t": self.sim.t, "gates_passed": passed, "outcome": outcome, "missed_gate": missed}
        obs = self._obs(o) if o is not None else np.zeros(12, dtype=np.float32)
        return obs, float(reward), bool(terminated), bool(truncated), info

    def render(self):
        if self.render_mode == "rgb_array":
            return self.sim.camera()
        return None


class BalanceEnv(gym.Env):
    """`skibot/Balance-v0`: the lower level's task (paper figs. 5-6). The scenario's own upper
    level commands (the `carving` preset by default: the radius programme's alternating turns at
    the ski's smallest radius); the agent drives the three motors in place of the low-level
    controller, for `ticks` control ticks per step (10: 100 Hz). Observation (from the sensors
    and the command only): the three encoders (rad), gyro rate (rad/s), inclination unit (rad),
    the two leg forces over the robot's weight, GPS speed (m/s) and the commanded curvature (1/m).
    Action in [-1, 1]^3: motor velocities over the motors' no-load speed. Reward per step:
    `1 - (true CoP / b_sr)^2` (the true stability index, eq. 16) less 5 times the error of the
    true path curvature against the command; -100 for a fall. Terminated on a fall or the run's
    end; truncated at the duration."""

    metadata = {"render_modes": []}

    def __init__(self, scenario=None, preset="carving", overrides=None, ticks=10):
        if scenario is not None:
            preset = None
        self.sim = Sim(scenario=scenario, preset=preset, overrides=overrides, builtin=True)
        self.ticks = int(ticks)
        self.observation_space = spaces.Box(-OBS_BOUND, OBS_BOUND, shape=(9,), dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)
        self._weight = 19.0 * 9.81

    def _obs(self, f):
        s, c = f["sensor"], f["command"]
        v = list(s["encoders"]) + [s["gyro_rate"], s["inclination"]]
        v += [x / self._weight for x in s["force"]] + [s["gps_speed"], c["curvature"]]
        return np.clip(np.nan_to_num(np.array(v, dtype=np.float32)), -OBS_BOUND, OBS_BOUND)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        if seed is None:
            seed = int(self.np_random.integers(0, 2**31 - 1))
        self.sim.reset(seed=seed)
        f = self.sim.step_lower([0.0, 0.0, 0.0], 1)
        return self._obs(f), {"t": self.sim.t}

    def step(self, action):
        a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0) * self.sim.max_motor_speed
        f = self.sim.step_lower([float(x) for x in a], self.ticks)
        tr = self.sim.truth()
        outcome = self.sim.outcome
        cmd = f["command"]["curvature"] if f is not None else 0.0
        reward = 1.0 - min(1.0, tr["cop_ratio"]) ** 2 - 5.0 * abs(tr["curvature"] - cmd)
        if outcome == "fell":
            reward -= 100.0
        terminated = outcome is not None and outcome != "timeout"
        truncated = outcome == "timeout"
        obs = self._obs(f) if f is not None else np.zeros(9, dtype=np.float32)
        return obs, float(reward), bool(terminated), bool(truncated), {"t": self.sim.t, "outcome": outcome}


gym.register(id="skibot/Slalom-v0", entry_point="skibot.envs:SlalomEnv", max_episode_steps=1800)
gym.register(id="skibot/Balance-v0", entry_point="skibot.envs:BalanceEnv", max_episode_steps=3000)
