"""The robot as MJCF, proved by MuJoCo itself: it loads and steps without a
warning, and its mass, centre of mass and inertia at random shapes are the
project's own."""

import mujoco
import numpy as np
import pytest

import catrobot

JOINTS = ["q2", "q3", "q5", "q7", "q9"]


def locked(model, data, q):
    """Total mass, centre of mass and inertia about it that MuJoCo computes
    at shape `q`, with the front torso at the origin, unrotated."""
    data.qpos[:] = 0
    data.qpos[3] = 1.0
    for name, v in zip(JOINTS, q):
        data.joint(name).qpos[0] = v
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    root = model.body("front_torso").id
    com = data.subtree_com[root].copy()
    inertia = np.zeros((3, 3))
    for b in range(1, model.nbody):
        rot = data.ximat[b].reshape(3, 3)
        p = data.xipos[b] - com
        inertia += rot @ np.diag(model.body_inertia[b]) @ rot.T
        inertia += model.body_mass[b] * (p @ p * np.eye(3) - np.outer(p, p))
    return model.body_subtreemass[root], com, inertia


@pytest.mark.parametrize("yoke_mass_kg", [0.052, 1e-7])
def test_mujocos_mass_properties_are_the_projects_at_random_shapes(yoke_mass_kg):
    model = mujoco.MjModel.from_xml_string(catrobot.mjcf(yoke_mass_kg=yoke_mass_kg))
    data = mujoco.MjData(model)
    rng = np.random.default_rng(7)
    for _ in range(20):
        q = [
            rng.uniform(0, np.pi / 2),
            rng.uniform(0, np.pi / 2),
            rng.uniform(-np.pi, np.pi),
            rng.uniform(0, np.pi),
            rng.uniform(-np.pi, np.pi),
        ]
        mass, com, inertia = locked(model, data, q)
        want_mass, want_com, want_inertia = catrobot.mass_properties(q, yoke_mass_kg)
        want_com, want_inertia = np.array(want_com), np.array(want_inertia)
        assert abs(mass - want_mass) <= 1e-9 * want_mass
        np.testing.assert_allclose(com, want_com, rtol=0, atol=1e-9 * 0.15)
        scale = np.abs(want_inertia).max()
        np.testing.assert_allclose(inertia, want_inertia, rtol=0, atol=1e-9 * scale)


def test_mujoco_loads_and_steps_the_robot_without_a_warning():
    model = mujoco.MjModel.from_xml_string(catrobot.mjcf())
    data = mujoco.MjData(model)
    assert [model.joint(i).name for i in range(model.njnt)] == ["root", "q2", "q5", "q7", "q9", "q3"]
    assert [model.actuator(i).name for i in range(model.nu)] == [
        "servo2", "servo3", "servo5", "servo7", "servo9"
    ]
    np.testing.assert_allclose(model.joint("q2").range, [0, np.pi / 2])
    np.testing.assert_allclose(model.joint("q7").range, [0, np.pi])
    assert not model.jnt_limited[model.joint("q5").id]
    for _ in range(2000):  # 0.4 s of the fall, servos holding
        mujoco.mj_step(model, data)
    assert all(w.number == 0 for w in data.warning), [w.number for w in data.warning]
    assert np.isfinite(data.qpos).all()


@pytest.mark.parametrize("yoke_mass_kg", [0.0, -1.0, float("nan"), 1e300])
def test_a_yoke_mass_the_format_cannot_carry_is_refused_by_name(yoke_mass_kg):
    with pytest.raises(ValueError, match="yoke_mass_kg"):
        catrobot.mjcf(yoke_mass_kg=yoke_mass_kg)
