"""The Gymnasium contract of catrobot's envs, and their agreement with Rust."""

import json
import pathlib
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode

import catrobot
from catrobot import CatRobotEnv, CatRobotVectorEnv

FIXTURE = pathlib.Path(__file__).parent / "fixtures" / "trajectories.json"
TIME = catrobot.OBS_NAMES.index("time since release, s [sensor]")


def f32(bits):
    return np.array(bits, dtype=np.uint32).view(np.float32)


def f64(bits):
    return np.array([bits], dtype=np.uint64).view(np.float64)[0]


@pytest.mark.parametrize("env_id", ["CatRobot-v0", "CatRobotRobust-v0"])
def test_check_env_passes_without_warnings(env_id):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env = gym.make(env_id)
        check_env(env.unwrapped)
        assert env.observation_space.dtype == np.float32
        assert env.action_space.dtype == np.float32
        assert env.observation_space.shape == (catrobot.OBS_DIM,)
        assert env.action_space.shape == (catrobot.ACT_DIM,)


@pytest.mark.parametrize("run", json.loads(FIXTURE.read_text())["runs"], ids=lambda r: r["preset"])
def test_trajectories_equal_the_rust_env_bit_for_bit(run):
    env = CatRobotEnv(preset=run["preset"])
    for ep in run["episodes"]:
        obs, _ = env.reset(seed=ep["reset_seed"])
        np.testing.assert_array_equal(obs.view(np.uint32), ep["observations"][0])
        for k, s in enumerate(ep["steps"]):
            obs, reward, terminated, truncated, info = env.step(f32(s["action"]))
            np.testing.assert_array_equal(obs.view(np.uint32), ep["observations"][k + 1])
            assert reward == f64(s["reward"])
            assert (terminated, truncated) == (s["terminated"], s["truncated"])
        for key, value in ep["outcome"].items():
            expected = value if isinstance(value, bool) else f64(value)
            assert info[key] == expected, key


def test_the_vector_env_equals_single_envs():
    n, seed = 5, 40
    vec = CatRobotVectorEnv(n, preset="robust", threads=2)
    singles = [CatRobotEnv(preset="robust") for _ in range(n)]
    obs, _ = vec.reset(seed=seed)
    for i, e in enumerate(singles):
        np.testing.assert_array_equal(obs[i], e.reset(seed=seed + i)[0])
    rng = np.random.default_rng(0)
    ended = 0
    for _ in range(120):
        actions = rng.uniform(-1, 1, (n, catrobot.ACT_DIM)).astype(np.float32)
        obs, rewards, terminated, truncated, infos = vec.step(actions)
        assert rewards.dtype == np.float64 and terminated.dtype == np.bool_
        for i, e in enumerate(singles):
            o, r, te, tr, info = e.step(actions[i])
            assert (r, te, tr) == (rewards[i], terminated[i], truncated[i])
            if te or tr:
                ended += 1
                assert infos["_final_obs"][i] and infos["_final_info"][i]
                np.testing.assert_array_equal(infos["final_obs"][i], o)
                for key in ("flip_deg", "energy_j", "success", "tilt_back_deg"):
                    assert infos["final_info"][key][i] == info[key], key
                o, _ = e.reset()
            elif infos:
                assert not infos["_final_obs"][i]
            np.testing.assert_array_equal(obs[i], o)
    assert ended >= 2 * n


def test_autoreset_is_same_step_as_declared():
    vec = gym.make_vec("CatRobot-v0", num_envs=3, vectorization_mode="vector_entry_point")
    assert isinstance(vec, CatRobotVectorEnv)
    assert vec.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    obs, _ = vec.reset(seed=1)
    assert (obs[:, TIME] == 0).all()
    zero = np.zeros((3, catrobot.ACT_DIM), np.float32)
    for step in range(1, 200):
        obs, _, terminated, truncated, infos = vec.step(zero)
        done = terminated | truncated
        if done.any():
            break
        assert np.allclose(obs[:, TIME], step / 50)
    assert done.all(), "identical releases end together"
    assert (obs[:, TIME] == 0).all(), "obs is already the next episode's first"
    assert all(fo[TIME] > 0 for fo in infos["final_obs"])
    assert infos["_final_info"].all()
    # The next step is a normal step of the new episodes.
    obs, *_ = vec.step(zero)
    assert np.allclose(obs[:, TIME], 1 / 50)


def test_seeded_resets_repeat_and_unseeded_ones_continue():
    env = CatRobotEnv(preset="robust")
    a, _ = env.reset(seed=3)
    b, _ = env.reset()
    c, _ = env.reset(seed=3)
    np.testing.assert_array_equal(a, c)
    assert not np.array_equal(a, b)
    vec = CatRobotVectorEnv(2, preset="robust")
    x, _ = vec.reset(seed=[9, 9])
    np.testing.assert_array_equal(x[0], x[1])


def test_async_vector_env_by_id():
    envs = gym.make_vec("CatRobotRobust-v0", num_envs=2, vectorization_mode="async")
    try:
        obs, _ = envs.reset(seed=5)
        assert obs.shape == (2, catrobot.OBS_DIM)
        for _ in range(40):
            obs, rewards, *_ = envs.step(envs.action_space.sample())
        assert np.isfinite(rewards).all()
    finally:
        envs.close()


@pytest.mark.parametrize(
    "action, message",
    [
        (np.array([0, 0, np.nan, 0, 0], np.float32), "not finite"),
        (np.array([0, np.inf, 0, 0, 0], np.float32), "not finite"),
        (np.zeros(4, np.float32), "shape"),
        (np.zeros((1, 5), np.float32), "shape"),
        (np.zeros(5, np.int64), "dtype"),
        (np.zeros(5, bool), "dtype"),
        ("fast", "dtype"),
    ],
)
def test_bad_actions_raise_and_leave_the_state_untouched(action, message):
    env, fresh = CatRobotEnv(), CatRobotEnv()
    env.reset(seed=2)
    fresh.reset(seed=2)
    good = np.full(5, 0.5, np.float32)
    env.step(good)
    fresh.step(good)
    with pytest.raises(ValueError, match=message):
        env.step(action)
    a, b = env.step(good), fresh.step(good)
    np.testing.assert_array_equal(a[0], b[0])
    assert a[1:4] == b[1:4]


def test_bad_actions_in_the_vector_env():
    vec = CatRobotVectorEnv(2)
    vec.reset(seed=0)
    with pytest.raises(ValueError, match=r"action\[1\] \(servo 3"):
        vec.step(np.array([[0, 0, 0, 0, 0], [0, np.nan, 0, 0, 0]], np.float32))
    with pytest.raises(ValueError, match="shape"):
        vec.step(np.zeros((3, 5), np.float32))
    with pytest.raises(ValueError, match="dtype"):
        vec.step(np.zeros((2, 5), np.int32))


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"preset": "windy"}, "preset"),
        ({"action_mode": "torque"}, "action_mode"),
        ({"reward": {"energy_per_joule": 1.0}}, r"reward\[\"energy_per_joule\"\]: no such field"),
        ({"reward": {"success": float("nan")}}, r"reward\[\"success\"\] must be a finite number"),
        ({"reward": {"success": True}}, r"reward\[\"success\"\] must be a number"),
        ({"reward": {"success": "big"}}, r"reward\[\"success\"\] must be a number"),
        ({"landing": {"substeps": 2.5}}, r"landing\[\"substeps\"\] must be a whole number"),
        ({"landing": {"servos": "limp"}}, "landing"),
        ({"landing": {"stall_torque_nm": -1.0}}, r"stall_torque_nm = -1 must be in \(0, 1000\]"),
        ({"landing": "yes"}, "landing must be"),
        ({"render_mode": "human"}, "render_mode"),
        ({"render_mode": "rgb"}, "render_mode"),
    ],
)
def test_bad_arguments_name_the_field(kwargs, message):
    with pytest.raises(ValueError, match=message):
        CatRobotEnv(**kwargs)


def test_bad_vector_arguments():
    with pytest.raises(ValueError, match="num_envs"):
        CatRobotVectorEnv(0)
    with pytest.raises(ValueError, match="threads"):
        CatRobotVectorEnv(2, threads=0)
    with pytest.raises(ValueError, match="seed"):
        CatRobotVectorEnv(2).reset(seed=[1, 2, 3])


def test_step_after_the_end_raises():
    env = CatRobotEnv()
    env.reset(seed=0)
    while True:
        *_, terminated, truncated, info = env.step(np.zeros(5, np.float32))
        if terminated or truncated:
            break
    assert {"flip_deg", "tilt_front_deg", "energy_j", "w1_j", "success"} <= set(info)
    with pytest.raises(ValueError, match="reset"):
        env.step(np.zeros(5, np.float32))


def test_the_landing_runs_through_rapier():
    env = CatRobotEnv(landing={"stall_torque_nm": 2.0, "duration_s": 0.3})
    env.reset(seed=0)
    steps = 0
    while True:
        obs, _, terminated, truncated, info = env.step(np.zeros(5, np.float32))
        steps += 1
        if terminated or truncated:
            break
    assert terminated and "landing" in info
    assert info["landing"]["duration_s"] == pytest.approx(0.3, abs=0.02)
    assert set(info["landing"]) >= {"on_feet", "at_rest", "rest_tilt_front_deg", "peak_force_n"}
    assert steps > info["episode_length"] - 1 > 0


def test_render_draws_the_robot_falling():
    env = gym.make("CatRobot-v0", render_mode="rgb_array")
    env.reset(seed=0)
    first = env.render()
    assert first.shape == (600, 480, 3) and first.dtype == np.uint8
    for _ in range(20):
        env.step(np.zeros(5, np.float32))
    later = env.render()
    assert (first != later).any(axis=2).sum() > 50, "the robot moved"
    assert CatRobotEnv().render() is None
    vec = CatRobotVectorEnv(2, render_mode="rgb_array")
    vec.reset(seed=0)
    frames = vec.render()
    assert len(frames) == 2 and frames[0].shape == (600, 480, 3)


def test_the_robust_preset_carries_the_sensor_errors_and_paper_does_not():
    # The encoders are 12 bit in `robust`: every joint angle the robot reads
    # is a multiple of 2 pi / 4096. The gyro carries a bias drawn per release.
    quantum = 2 * np.pi / 4096
    joints = [catrobot.OBS_NAMES.index(f"q{k} {w}") for k, w in
              [(2, "fore-leg swing, rad [sensor]"), (3, "hind-leg swing, rad [sensor]"),
               (7, "waist bend, rad [sensor]")]]
    robust = CatRobotEnv(preset="robust")
    paper = CatRobotEnv(preset="paper")
    action = np.full(5, 0.37, dtype=np.float32)
    robust.reset(seed=4)
    paper.reset(seed=4)
    for _ in range(5):
        r_obs = robust.step(action)[0]
        p_obs = paper.step(action)[0]
    r = r_obs[joints].astype(np.float64) / quantum
    p = p_obs[joints].astype(np.float64) / quantum
    assert np.all(np.abs(r - np.round(r)) < 1e-3), r
    assert np.any(np.abs(p - np.round(p)) > 1e-2), p
    # Seeded: the same seed gives the same errors.
    again = CatRobotEnv(preset="robust")
    again.reset(seed=4)
    for _ in range(5):
        a_obs = again.step(action)[0]
    np.testing.assert_array_equal(a_obs, r_obs)
    assert catrobot.OBS_NAMES[-1].endswith("[estimate]")
