"""The robot as URDF, proved by PyBullet itself: it loads without a warning,
and its mass, centre of mass and inertia at random shapes are the project's
own."""

import subprocess
import sys

import numpy as np
import pybullet
import pytest

import catrobot
from conftest import random_shapes

JOINTS = ["q2", "q3", "q5", "q7", "q9"]


@pytest.fixture
def bullet():
    client = pybullet.connect(pybullet.DIRECT)
    yield client
    pybullet.disconnect(client)


def load(client, tmp_path, yoke_mass_kg):
    path = tmp_path / "cat.urdf"
    path.write_text(catrobot.urdf(yoke_mass_kg=yoke_mass_kg))
    return pybullet.loadURDF(str(path), flags=pybullet.URDF_USE_INERTIA_FROM_FILE, physicsClientId=client)


def locked(client, robot, q):
    """Total mass, centre of mass (from the front torso's link origin) and
    inertia about it that PyBullet computes at shape `q`."""
    names = [pybullet.getJointInfo(robot, j, physicsClientId=client)[1].decode() for j in range(5)]
    for name, v in zip(JOINTS, q):
        pybullet.resetJointState(robot, names.index(name), v, physicsClientId=client)
    pybullet.resetBasePositionAndOrientation(robot, [0, 0, 0], [0, 0, 0, 1], physicsClientId=client)
    base = pybullet.getDynamicsInfo(robot, -1, physicsClientId=client)
    pos, orn = pybullet.getBasePositionAndOrientation(robot, physicsClientId=client)
    origin = np.array(pos) - np.array(base[3])  # the base's link frame, unrotated
    bodies = [(base[0], np.array(pos), orn, base[2])]
    for j in range(5):
        info = pybullet.getDynamicsInfo(robot, j, physicsClientId=client)
        state = pybullet.getLinkState(robot, j, computeForwardKinematics=True, physicsClientId=client)
        bodies.append((info[0], np.array(state[0]), state[1], info[2]))
    mass = sum(b[0] for b in bodies)
    com = sum(b[0] * b[1] for b in bodies) / mass
    inertia = np.zeros((3, 3))
    for m, x, orn, diag in bodies:
        rot = np.array(pybullet.getMatrixFromQuaternion(orn)).reshape(3, 3)
        r = x - com
        inertia += rot @ np.diag(diag) @ rot.T + m * (r @ r * np.eye(3) - np.outer(r, r))
    return mass, com - origin, inertia


@pytest.mark.parametrize("yoke_mass_kg", [0.052, 1e-7])
def test_pybullets_mass_properties_are_the_projects_at_random_shapes(bullet, tmp_path, yoke_mass_kg):
    robot = load(bullet, tmp_path, yoke_mass_kg)
    for q in random_shapes(11):
        mass, com, inertia = locked(bullet, robot, q)
        want_mass, want_com, want_inertia = catrobot.mass_properties(q, yoke_mass_kg)
        want_inertia = np.array(want_inertia)
        assert abs(mass - want_mass) <= 1e-9 * want_mass
        np.testing.assert_allclose(com, want_com, rtol=0, atol=1e-9 * 0.15)
        np.testing.assert_allclose(inertia, want_inertia, rtol=0, atol=1e-9 * np.abs(want_inertia).max())


def test_the_joints_carry_the_contracts_types_limits_and_servos(bullet, tmp_path):
    robot = load(bullet, tmp_path, 0.052)
    info = {
        pybullet.getJointInfo(robot, j, physicsClientId=bullet)[1].decode(): pybullet.getJointInfo(
            robot, j, physicsClientId=bullet
        )
        for j in range(5)
    }
    assert sorted(info) == sorted(JOINTS)
    assert all(i[2] == pybullet.JOINT_REVOLUTE for i in info.values())
    np.testing.assert_allclose(info["q2"][8:10], [0, np.pi / 2])
    np.testing.assert_allclose(info["q7"][8:10], [0, np.pi])
    # Legs: 1 N m at the servo is 0.607 N m at the joint, and 15 rad/s 15 / 0.607.
    np.testing.assert_allclose(info["q2"][10:12], [0.607, 15 / 0.607])
    np.testing.assert_allclose(info["q5"][10:12], [1.0, 15.0])


def test_pybullet_loads_it_without_a_warning(tmp_path):
    path = tmp_path / "cat.urdf"
    path.write_text(catrobot.urdf())
    script = (
        "import pybullet as p; c = p.connect(p.DIRECT); "
        f"p.loadURDF({str(path)!r}, flags=p.URDF_USE_INERTIA_FROM_FILE); print('loaded')"
    )
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True)
    text = out.stdout + out.stderr
    assert "loaded" in text
    assert "warning" not in text.lower(), text


@pytest.mark.parametrize("yoke_mass_kg", [0.0, float("nan")])
def test_a_yoke_mass_the_format_cannot_carry_is_refused_by_name(yoke_mass_kg):
    with pytest.raises(ValueError, match="yoke_mass_kg"):
        catrobot.urdf(yoke_mass_kg=yoke_mass_kg)
