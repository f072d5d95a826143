"""Hostile input to the Python package: numbers, seeds, arrays and threads
that a careless or hostile caller may pass. Each is refused with an exception
that names what is wrong, or handled as Gymnasium means it; none crashes the
interpreter or runs unbounded."""

import copy
import pickle
import threading

import gymnasium
import numpy as np
import pytest

from catrobot import CatRobotEnv, CatRobotVectorEnv

HOSTILE_NUMBERS = [0, -1, float("nan"), float("inf"), -float("inf"), 1e300, 1e-300, 2**64 - 1]


@pytest.mark.parametrize("value", HOSTILE_NUMBERS)
@pytest.mark.parametrize("field", ["energy_per_j", "precise_scale_deg", "success_tilt_deg", "still_scale_rad_s"])
def test_reward_fields_are_checked_where_they_are_given(field, value):
    try:
        env = CatRobotEnv(reward={field: value})
    except ValueError as e:
        assert field in str(e), e
        return
    obs, _ = env.reset(seed=0)
    _, reward, *_ = env.step(np.zeros(5, np.float32))
    assert np.isfinite(reward)


@pytest.mark.parametrize(
    "field, value",
    [("solver_iterations", 0), ("friction", -1.0), ("substeps", 0), ("restitution", 2.0), ("duration_s", float("nan"))],
)
def test_landing_settings_rapier_refuses_are_refused_by_the_constructor(field, value):
    for make in (lambda: CatRobotEnv(landing={field: value}), lambda: CatRobotVectorEnv(2, landing={field: value})):
        with pytest.raises(ValueError, match=field):
            make()


def test_numpy_scalars_are_numbers_in_configs():
    env = CatRobotEnv(reward={"energy_per_j": np.float32(2.0)}, landing={"substeps": np.int64(16)})
    env.reset(seed=0)


@pytest.mark.parametrize("num_envs", [0, -1, 10**9, 2**59])
def test_vector_env_sizes_are_bounded_before_anything_is_allocated(num_envs):
    with pytest.raises((ValueError, OverflowError), match="num_envs|int"):
        CatRobotVectorEnv(num_envs)


@pytest.mark.parametrize("threads", [0, 10**6])
def test_thread_counts_are_bounded(threads):
    with pytest.raises((ValueError, OverflowError), match="threads"):
        CatRobotVectorEnv(2, threads=threads)


@pytest.mark.parametrize("seed", [2**64, -1])
def test_seeds_outside_the_64_bit_range_are_refused(seed):
    with pytest.raises(ValueError, match="seed"):
        CatRobotEnv().reset(seed=seed)
    with pytest.raises(ValueError, match="seed"):
        CatRobotVectorEnv(2).reset(seed=seed)


@pytest.mark.parametrize("seed", ["1234", 1.9, True, [1, 2]])
def test_seeds_that_are_not_whole_numbers_are_refused(seed):
    with pytest.raises(TypeError, match="seed"):
        CatRobotEnv().reset(seed=seed)


def test_vector_seeds_are_whole_numbers_each():
    v = CatRobotVectorEnv(2)
    for bad in (["1", "2"], [1.9, 2.9], "12"):
        with pytest.raises((TypeError, ValueError), match="seed"):
            v.reset(seed=bad)
    a, _ = v.reset(seed=[np.int64(3), 4])
    b, _ = v.reset(seed=3)
    np.testing.assert_array_equal(a, b)


def test_a_numpy_seed_is_the_same_seed():
    env = CatRobotEnv(preset="robust")
    a, _ = env.reset(seed=np.int64(3))
    b, _ = env.reset(seed=3)
    np.testing.assert_array_equal(a, b)


def test_step_before_the_first_reset_says_so():
    for env, action in ((CatRobotEnv(), np.zeros(5, np.float32)), (CatRobotVectorEnv(2), np.zeros((2, 5), np.float32))):
        with pytest.raises(gymnasium.error.ResetNeeded, match="before the first reset"):
            env.step(action)


def test_a_closed_env_refuses_every_call_but_close():
    for env, action in ((CatRobotEnv(), np.zeros(5, np.float32)), (CatRobotVectorEnv(2), np.zeros((2, 5), np.float32))):
        env.reset(seed=0)
        env.close()
        for call in (lambda: env.reset(seed=0), lambda: env.step(action)):
            with pytest.raises(gymnasium.error.ClosedEnvironmentError):
                call()
        env.close()


def test_snapshots_raise_a_type_error_that_says_why():
    for env in (CatRobotEnv(), CatRobotVectorEnv(2)):
        env.reset(seed=0)
        for snap in (pickle.dumps, copy.deepcopy, copy.copy):
            with pytest.raises(TypeError, match="same seed"):
                snap(env)


def test_a_misaligned_action_array_is_copied_and_stepped_as_its_values():
    raw = np.zeros(5 * 4 + 1, np.uint8)
    misaligned = raw[1:].view(np.float32)
    assert not misaligned.flags.aligned
    misaligned[:] = [0.0, 0.0, 0.5, 0.0, 0.5]
    a, b = CatRobotEnv(), CatRobotEnv()
    a.reset(seed=0)
    b.reset(seed=0)
    np.testing.assert_array_equal(a.step(misaligned)[0], b.step(np.array([0, 0, 0.5, 0, 0.5], np.float32))[0])


def test_a_thread_writing_the_actions_during_step_does_not_change_the_step():
    n = 64
    actions = np.full((n, 5), 0.5, np.float32)
    stop = threading.Event()

    def scribble():
        while not stop.is_set():
            actions[:] = np.nan
            actions[:] = 0.5

    v = CatRobotVectorEnv(n, threads=2)
    v.reset(seed=0)
    writer = threading.Thread(target=scribble)
    writer.start()
    try:
        for _ in range(50):
            try:
                obs, *_ = v.step(actions)
            except ValueError as e:
                # NaN was in the copy taken: the whole step is refused.
                assert "not finite" in str(e)
                continue
            assert np.isfinite(obs).all()
    finally:
        stop.set()
        writer.join()


@pytest.mark.parametrize("bad", [np.full(5, np.nan, np.float32), np.zeros(4, np.float32), np.zeros(5, np.int64), "x"])
def test_hostile_actions_are_refused_by_name_and_leave_the_state(bad):
    env = CatRobotEnv()
    obs, _ = env.reset(seed=0)
    with pytest.raises(ValueError):
        env.step(bad)
    again = CatRobotEnv()
    o2, _ = again.reset(seed=0)
    np.testing.assert_array_equal(env.step(np.zeros(5, np.float32))[0], again.step(np.zeros(5, np.float32))[0])
