"""Tests of the Python package (run by tools/test after the wheel is installed):

    python3 crates/skibot-py/tests/test_skibot.py
"""
import math
import warnings

import numpy as np

import skibot


def _refused(exc, call, what):
    """The exception `call()` raises, asserting it is `exc` (`what` says what should not pass)."""
    try:
        call()
    except exc as e:
        return e
    raise AssertionError(what)


def test_a_run_from_python_is_the_run_of_its_seed():
    a = skibot.run(seed=11)
    b = skibot.run(preset="paper", seed=11)
    assert a == b, "the same scenario and seed give the same summary"
    assert a["outcome"] == "finished" and a["gates_passed"] == a["gates_total"] == 4
    c = skibot.run(seed=12)
    assert c["time_s"] != a["time_s"]


def test_a_scenario_given_as_a_dict_is_the_file_it_stands_for():
    d = {"terrain": {"slope_deg": 8.0}, "course": {"start_speed_mps": 3.0}, "sim": {"duration_s": 8.0}}
    flat = {"terrain.slope_deg": 8.0, "course.start_speed_mps": 3.0, "sim.duration_s": 8.0}
    assert skibot.run(d, seed=5) == skibot.run(overrides=flat, seed=5)
    carving = skibot.run({"preset": "carving", "sim": {"duration_s": 5.0}}, seed=2)
    assert carving == skibot.run(preset="carving", overrides={"sim.duration_s": 5.0}, seed=2)
    for bad, field in [
        ({"terrain": {"slope_degg": 8}}, "slope_degg"),
        ({"robot": {"torso_mass_kg": 1e8}}, "robot.torso_mass_kg"),
        ({"robot": 5}, "robot"),
    ]:
        e = _refused(ValueError, lambda: skibot.Sim(bad), f"{bad} accepted")
        assert field in str(e), (field, str(e))
    e = _refused(TypeError, lambda: skibot.Sim(42), "a number accepted as a scenario")
    assert "scenario" in str(e)


def test_a_builtin_sim_runs_as_run_does():
    s = skibot.Sim(builtin=True)
    assert s.reset(seed=11) is None
    assert s.run() == skibot.run(seed=11)


def test_the_upper_level_stepped_from_python_drives_the_robot():
    sim = skibot.Sim()
    obs = sim.reset(seed=3)
    assert set(obs) == {"t", "seq", "lower", "gps_speed", "perception", "frame"}
    assert obs["t"] == 0.0 and obs["seq"] == 1
    steps, ys = 0, []
    while obs is not None and steps < 150:
        obs = sim.step(0.08, 0.30)  # a steady left turn
        steps += 1
        ys.append(sim.truth()["y"])
        if obs is not None:
            # 30 Hz upper steps on a 1 kHz clock
            assert abs(obs["t"] - steps / 30.0) < 1.5e-3, (obs["t"], steps)
    assert ys[-1] > ys[0] + 1.0, "a left turn moves the robot to +y"
    lower = sim.step(0.0, 0.30)["lower"]
    assert 0.0 < lower["speed"] < 10.0 and -1.0 <= lower["stability_index"] <= 1.0


def test_the_camera_frame_is_handed_over_without_a_copy():
    sim = skibot.Sim(overrides={"perception.source": "vision"})
    sim.reset(seed=2)
    a = sim.camera()
    assert a.shape == (200, 320, 3) and a.dtype == np.uint8
    # the frame's own buffer, made in Rust, not a copy numpy made
    assert not a.flags.owndata and type(a.base.base if a.base.base is not None else a.base).__name__ == "PySliceContainer"
    # asked again in the same step: rendered again (from the pose now, a tick on) into the
    # fresh buffer, not a black one
    again = sim.camera()
    assert not np.shares_memory(a, again)
    assert np.abs(a.astype(float) - again).mean() < 3.0 and abs(a.mean() - again.mean()) < 2.0
    kept = a.copy()
    for _ in range(10):
        sim.step(0.0, 0.30)
    b = sim.camera()
    # the next frame is another buffer: the first is left as it was
    assert not np.shares_memory(a, b)
    assert np.array_equal(a, kept) and not np.array_equal(a, b)
    assert 60 < a.mean() < 250, "snow and sky are bright"
    plain = skibot.Sim()
    plain.reset(seed=2)
    assert plain.camera() is None


def test_a_straight_run_misses_the_gates_and_ends():
    sim = skibot.Sim()
    obs = sim.reset(seed=3)
    while obs is not None:
        obs = sim.step(0.0, 0.30)
    assert sim.outcome in ("missed_gate", "off_course", "timeout"), sim.outcome
    s = sim.summary()
    assert s["outcome"] == sim.outcome and s["gates_passed"] < 4


def test_bad_input_is_a_value_error_that_names_the_field():
    for overrides, field in [
        ({"terrain.slope_degg": 8}, "slope_degg"),
        ({"terrain.slope_deg": float("nan")}, "terrain.slope_deg"),
        ({"control.kp_inclination": -1.0}, "control.kp_inclination"),
    ]:
        e = _refused(ValueError, lambda: skibot.Sim(overrides=overrides), f"{overrides} accepted")
        assert field in str(e), (field, str(e))
    e = _refused(ValueError, lambda: skibot.Sim(preset="nonesuch"), "an unknown preset accepted")
    assert "nonesuch" in str(e)
    sim = skibot.Sim()
    sim.reset(seed=1)
    e = _refused(ValueError, lambda: sim.step(math.nan, 0.3), "NaN accepted")
    assert "curvature" in str(e)


def test_the_slalom_environment_passes_gymnasiums_checker():
    import gymnasium as gym
    from gymnasium.utils.env_checker import check_env

    env = gym.make("skibot/Slalom-v0", render_mode="rgb_array")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)
    obs, info = env.reset(seed=2)
    assert obs.shape == (14,) and obs.dtype == np.float32
    img = env.render()
    assert img.shape == (200, 320, 3) and img.dtype == np.uint8 and img.std() > 1.0
    # a simple steering policy: toward a point beside the tracked gate, on the side the
    # observation says it is passed on; it passes gates, and the reward says so
    total, done, info, headings = 0.0, False, {}, []
    while not done:
        headings.append(obs[13])
        # (the distance is over perception.range_m, 20 m)
        bearing, dist, seen, side = obs[8], 20.0 * obs[9], obs[10], obs[12]
        aim = bearing + side * np.arctan2(0.8, max(dist, 1.0)) if seen > 0 else 0.0
        a = np.array([np.clip(2.0 * aim, -1, 1), 0.0], dtype=np.float32)
        obs, r, term, trunc, info = env.step(a)
        total += r
        done = term or trunc
    assert info["gates_passed"] >= 2 and total > 40.0, (info, total)
    # the dead-reckoned heading follows the slalom: both ways of the fall line, never across it
    assert min(headings) < -0.1 and max(headings) > 0.1 and max(map(abs, headings)) < 1.2, headings
    # the same seed, the same episode
    o1, _ = env.reset(seed=9)
    o2, _ = env.reset(seed=9)
    assert np.array_equal(o1, o2)


def test_an_ended_slalom_needs_a_reset_and_a_non_finite_action_is_refused():
    import gymnasium as gym

    env = gym.make("skibot/Slalom-v0").unwrapped
    still = np.zeros(2, dtype=np.float32)
    _refused(gym.error.ResetNeeded, lambda: env.step(still), "stepped before reset")
    env.reset(seed=5)
    for bad in ([np.nan, 0.0], [0.0, np.inf]):
        a = np.array(bad, dtype=np.float32)
        e = _refused(ValueError, lambda: env.step(a), f"took {bad}")
        assert "actions[0]" in str(e), e
    # straight on: the robot leaves the first gate behind and the episode ends
    done, steps = False, 0
    while not done:
        _, _, term, trunc, _ = env.step(np.zeros(2, dtype=np.float32))
        done, steps = term or trunc, steps + 1
    assert term and steps < 1800, steps
    past = "stepped past the end: the batch would have begun a new episode"
    _refused(gym.error.ResetNeeded, lambda: env.step(still), past)
    obs, _ = env.reset(seed=5)
    assert obs.shape == (14,)
    venv = gym.make_vec("skibot/Slalom-v0", num_envs=2, vectorization_mode="vector_entry_point")
    venv.reset(seed=1)
    nan = np.array([[0.0, 0.0], [np.nan, 0.0]])
    e = _refused(ValueError, lambda: venv.step(nan), "the vectorised env took NaN")
    assert "actions[1]" in str(e), e
    venv.close()


def test_the_vectorised_slalom_steps_runs_as_the_single_environment_does():
    import gymnasium as gym

    n = 4
    venv = gym.make_vec("skibot/Slalom-v0", num_envs=n, vectorization_mode="vector_entry_point")
    obs, _ = venv.reset(seed=20)
    assert obs.shape == (n, 14)
    singles = [gym.make("skibot/Slalom-v0") for _ in range(n)]
    for k, e in enumerate(singles):
        o, _ = e.reset(seed=20 + k)
        assert np.array_equal(o, obs[k]), k
    rng = np.random.default_rng(0)
    ended = np.zeros(n, dtype=bool)
    for _ in range(60):
        a = rng.uniform(-0.3, 0.3, size=(n, 2))
        o, r, term, trunc, _ = venv.step(a)
        for k, e in enumerate(singles):
            if ended[k]:
                continue
            so, sr, st, su, _ = e.step(a[k])
            assert np.array_equal(so, o[k]) and sr == r[k] and st == term[k], k
            ended[k] = st or su
    venv.close()


def test_the_balance_environment_passes_the_checker_and_can_fall():
    import gymnasium as gym
    from gymnasium.utils.env_checker import check_env

    env = gym.make("skibot/Balance-v0")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)
    obs, _ = env.reset(seed=4)
    assert obs.shape == (9,)
    # the knees driven apart at full speed lift a ski and tip the robot over
    outcome, steps = None, 0
    while outcome is None and steps < 500:
        obs, r, term, trunc, info = env.step(np.array([1.0, -1.0, 0.0], dtype=np.float32))
        outcome, steps = info["outcome"], steps + 1
    assert outcome == "fell", outcome
    assert r < -50.0
    still = np.zeros(3, dtype=np.float32)
    _refused(gym.error.ResetNeeded, lambda: env.step(still), "stepped past the fall")
    env.reset(seed=4)
    inf = np.array([np.inf, 0.0, 0.0], dtype=np.float32)
    e = _refused(ValueError, lambda: env.step(inf), "took infinity")
    assert "action" in str(e), e


def test_the_lower_level_stepped_from_python_holds_the_robot():
    sim = skibot.Sim(preset="carving", builtin=True)
    sim.reset(seed=1)
    f = sim.step_lower([0.0, 0.0, 0.0], 1)
    assert set(f) == {"sensor", "command", "t"} and len(f["sensor"]["encoders"]) == 3
    for _ in range(100):  # a second with the motors held still
        f = sim.step_lower([0.0, 0.0, 0.0], 10)
    assert f is not None and sim.outcome is None
    assert abs(sim.t - 1.0) < 0.02
    assert sim.truth()["cop_ratio"] < 1.0


if __name__ == "__main__":
    tests = [(n, f) for n, f in sorted(globals().items()) if n.startswith("test_")]
    for name, f in tests:
        f()
        print("ok", name)
    print(f"{len(tests)} passed")
