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
| 8-10 | the tracked gate: bearing (rad), distance over perception's range (`perception.range_m`), confidence |
| 11 | gates seen in the frame, over 4 |
| 12 | the side the tracked gate is passed on: +1 at larger `y` than its fence (red, or blue with `course.flip_sides`), -1 at smaller, 0 when it is lost |
| 13 | the heading from the fall line the upper level dead-reckons (the reported path curvature times the GPS speed, from the start's heading), rad |

Action in [-1, 1]^2: curvature `a0 * max_curvature` (0.15 1/m), stance height `0.20 + 0.04 a1` m
(clipped to [-1, 1]; NaN or infinity is a `ValueError` that names the action).
Reward: metres closed toward the next gate's passing point (`navigation.line_clearance_m`
beyond its fence's end on its side; after the last gate, metres toward the finish line), +10 for
each gate passed, -2 per step for each 0.1
of the true centre of pressure beyond 0.5 `b_sr` (the paper's half of the support), -50 for a
fall or for stopping once under way (below 0.2 m/s for 1 s after having gone faster: turned
across the slope, the robot cannot start again). Terminated on a fall, stopping, leaving the slope, a gate left behind unpassed, or the finish;
truncated at the scenario's duration; stepping an episode that has ended, without `reset`,
raises `gymnasium.error.ResetNeeded`. The reward reads the plant's truth (a training signal);
the observation does not. Observation, action and reward are defined once, in Rust
(`crates/skibot-py/src/slalom.rs`), for the single environment (a batch of one) and the
vectorised one (`gym.make_vec("skibot/Slalom-v0", num_envs=N,
vectorization_mode="vector_entry_point")`: N runs stepped in one call, in parallel).
"""

import numpy as np

import gymnasium as gym
from gymnasium import spaces

from . import Sim, _overrides
from ._skibot import OBS_BOUND, SLALOM_MAX_CURVATURE as MAX_CURVATURE, SLALOM_STANCE as STANCE
from ._skibot import SlalomBatch

OBS = 14


def _env_overrides(overrides):
    """The scenario's overrides for an environment: the quickest line (the summary's yardstick,
    about 17 ms at each reset) is not computed unless asked for."""
    o = dict(overrides or {})
    o.setdefault("optimal.enabled", False)
    return o


def _obs_space(shape):
    return spaces.Box(-OBS_BOUND, OBS_BOUND, shape=shape, dtype=np.float32)


class SlalomEnv(gym.Env):
    """`skibot/Slalom-v0` (see the module's doc): a batch of one run, stepped in Rust."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(self, scenario=None, preset=None, overrides=None, render_mode=None):
        overrides = _env_overrides(overrides)
        if render_mode == "rgb_array":
            # the renderer on, without keeping frames (the camera is rendered on demand)
            overrides.setdefault("render.keep_every", 1_000_000)
        self.batch = SlalomBatch(1, scenario, preset, _overrides(overrides))
        self._ended = True
        self.render_mode = render_mode
        self.observation_space = _obs_space((OBS,))
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        if seed is None:
            seed = int(self.np_random.integers(0, 2**31 - 1))
        obs = self.batch.reset([seed])[0]
        self._ended = False
        return obs, {}

    def step(self, action):
        if self._ended:
            # the batch would start the next episode by itself (as the vectorised one does)
            raise gym.error.ResetNeeded("the episode has ended (or not begun): call reset()")
        a = np.asarray(action, dtype=np.float64).reshape(1, 2)
        obs, rew, term, trunc, passed = self.batch.step(a)
        self._ended = bool(term[0] or trunc[0])
        outcome = self.batch.outcomes()[0]
        info = {"gates_passed": int(passed[0]), "outcome": outcome}
        return obs[0], float(rew[0]), bool(term[0]), bool(trunc[0]), info

    def render(self):
        if self.render_mode == "rgb_array":
            return self.batch.camera(0)
        return None


class SlalomVecEnv(gym.vector.VectorEnv):
    """`n` runs of `skibot/Slalom-v0` stepped together in Rust (in parallel over the cores),
    no Python loop per run; a run that ends is reset at the next step (next-step autoreset),
    with the next seed."""

    metadata = {"autoreset_mode": gym.vector.AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs, scenario=None, preset=None, overrides=None, max_episode_steps=None):
        # episodes end with the scenario's duration (`sim.duration_s`), as the single one's
        del max_episode_steps
        self.batch = SlalomBatch(num_envs, scenario, preset, _overrides(_env_overrides(overrides)))
        self.num_envs = num_envs
        self.single_observation_space = _obs_space((OBS,))
        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.observation_space = _obs_space((num_envs, OBS))
        self.action_space = spaces.Box(-1.0, 1.0, shape=(num_envs, 2), dtype=np.float32)

    def reset(self, *, seed=None, options=None):
        if seed is None:
            seed = int(np.random.default_rng().integers(0, 2**31 - 1))
        seeds = [seed + k for k in range(self.num_envs)] if isinstance(seed, int) else list(seed)
        return self.batch.reset(seeds), {}

    def step(self, actions):
        obs, rew, term, trunc, passed = self.batch.step(np.asarray(actions, dtype=np.float64))
        return obs, rew, term, trunc, {"gates_passed": passed}


class BalanceEnv(gym.Env):
    """`skibot/Balance-v0`: the lower level's task (paper figs. 5-6). The scenario's own upper
    level commands (the `carving` preset by default: the radius programme's alternating turns at
    the ski's smallest radius); the agent drives the three motors in place of the low-level
    controller, for `ticks` control ticks per step (10: 100 Hz). Observation (from the sensors
    and the command only): the three encoders (rad), gyro rate (rad/s), inclination unit (rad),
    the two leg forces over the robot's weight, GPS speed (m/s) and the commanded curvature (1/m).
    Action in [-1, 1]^3: motor velocities over the motors' no-load speed (clipped; NaN or
    infinity is a `ValueError` that names the action; stepping an ended episode raises
    `gymnasium.error.ResetNeeded`). Reward per step:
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
        self._ended = True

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
        self._ended = False
        return self._obs(f), {"t": self.sim.t}

    def step(self, action):
        if self._ended:
            raise gym.error.ResetNeeded("the episode has ended (or not begun): call reset()")
        a = np.asarray(action, dtype=np.float64)
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action = {a.tolist()}: must be finite (motor velocities in [-1, 1])")
        a = np.clip(a, -1.0, 1.0) * self.sim.max_motor_speed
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
        self._ended = terminated or truncated
        return obs, float(reward), bool(terminated), bool(truncated), {"t": self.sim.t, "outcome": outcome}


gym.register(
    id="skibot/Slalom-v0",
    entry_point="skibot.envs:SlalomEnv",
    vector_entry_point="skibot.envs:SlalomVecEnv",
    max_episode_steps=1800,
)
gym.register(id="skibot/Balance-v0", entry_point="skibot.envs:BalanceEnv", max_episode_steps=3000)

