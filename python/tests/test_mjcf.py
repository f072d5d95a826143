"""The robot as MJCF, proved by MuJoCo itself: it loads and steps without a
warning, its mass, centre of mass and inertia at random shapes are the
project's own, and it flies the paper's schedule to the exact flip."""

import re

import mujoco
import numpy as np
import pytest

import catrobot
from conftest import random_shapes
from catrobot import _catrobot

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


@pytest.mark.parametrize("gear", [False, True])
@pytest.mark.parametrize("yoke_mass_kg", [0.052, 1e-7])
def test_mujocos_mass_properties_are_the_projects_at_random_shapes(yoke_mass_kg, gear):
    # With the gear, its feet on their stops (slide at 0): the flight's leg pair.
    model = mujoco.MjModel.from_xml_string(catrobot.mjcf(yoke_mass_kg=yoke_mass_kg, gear=gear))
    data = mujoco.MjData(model)
    for q in random_shapes(7):
        mass, com, inertia = locked(model, data, q)
        want_mass, want_com, want_inertia = catrobot.mass_properties(q, yoke_mass_kg, gear=gear)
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


FEET = [f"{legs}_{side}_foot" for legs in ("fore_legs", "hind_legs") for side in ("left", "right")]


def test_the_geared_robot_falls_with_its_feet_on_their_stops_and_lands_on_them():
    model = mujoco.MjModel.from_xml_string(catrobot.mjcf(gear=True))
    data = mujoco.MjData(model)
    assert [model.joint(i).name for i in range(model.njnt)] == [
        "root", "q2", FEET[0], FEET[1], "q5", "q7", "q9", "q3", FEET[2], FEET[3]
    ]
    slides = [model.joint(f).qposadr[0] for f in FEET]
    np.testing.assert_allclose(model.jnt_range[[model.joint(f).id for f in FEET]], [[0, 0.05]] * 4)
    # In flight the preload holds each foot on its stop: the flight's rigid leg pair.
    for _ in range(2000):
        mujoco.mj_step(model, data)
    assert data.ncon == 0
    assert np.abs(data.qpos[slides]).max() < 2e-5, data.qpos[slides]
    # Falling on, the feet meet the ground first and are pushed in along their struts.
    ground = model.geom("ground").id
    first, stroke = None, 0.0
    while first is None or data.time < first + 0.1:
        mujoco.mj_step(model, data)
        if data.ncon and first is None:
            first = data.time
            touching = {model.geom(c.geom2 if c.geom1 == ground else c.geom1).name for c in data.contact[: data.ncon]}
            assert touching <= set(FEET), touching
        stroke = max(stroke, data.qpos[slides].max())
    assert all(w.number == 0 for w in data.warning), [w.number for w in data.warning]
    assert 0.005 < stroke <= 0.05 + 1e-3, stroke


def test_the_urdf_refuses_the_gears_springs_by_name():
    with pytest.raises(ValueError, match="gear.spring_n_per_m"):
        catrobot.urdf(gear=True)


@pytest.mark.parametrize("yoke_mass_kg", [0.0, -1.0, float("nan"), 1e300])
def test_a_yoke_mass_the_format_cannot_carry_is_refused_by_name(yoke_mass_kg):
    with pytest.raises(ValueError, match="yoke_mass_kg"):
        catrobot.mjcf(yoke_mass_kg=yoke_mass_kg)


# The paper's schedule, beta = 60 deg, 8 rad/s, as docs/model.md gives it
# (servo side, rad/s): twists at 12.56 to 0.5 s, legs retract and extend at
# 0.607 * 8, the waist unbends at -7.48 from 0.5 to 0.64 s.
_SWING = np.radians(60) / 8.0
_LEGS = 0.607 * 8.0
PAPER_TIMES = [0.0, _SWING, 0.5 - _SWING, 0.5, 0.64]
PAPER_RATES = [
    [_LEGS, _LEGS, 12.56, 0.0, 12.56],
    [0.0, 0.0, 12.56, 0.0, 12.56],
    [-_LEGS, -_LEGS, 12.56, 0.0, 12.56],
    [0.0, 0.0, 0.0, -7.48, 0.0],
    [0.0] * 5,
]


def mujoco_flip(dt, t_end=0.65):
    """The paper's schedule flown by MuJoCo in zero gravity, its joints driven
    by velocity servos along the exact shape trajectory (each step's command
    reaches the exact angles at the step's end), the attitude MuJoCo's own.
    Returns MuJoCo's flip angle and the exact solver's, degrees."""
    xml = catrobot.mjcf(yoke_mass_kg=1e-7).replace('gravity="0 0 -9.81"', 'gravity="0 0 0"')
    xml = xml.replace('timestep="0.0002"', f'timestep="{dt!r}"')
    xml = re.sub(
        r'<position name="(servo\d)" joint="(q\d)"[^/]*/>',
        r'<velocity name="\1" joint="\2" kv="1000"/>',
        xml,
    )
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    n = int(round(t_end / dt))
    shape, _, exact = _catrobot.table_flight(PAPER_TIMES, PAPER_RATES, [(k + 1) * dt for k in range(n)])
    start, front, _ = _catrobot.table_flight(PAPER_TIMES, PAPER_RATES, [1e-12])
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.array(front).flatten())
    data.qpos[3:7] = quat
    for name, v in zip(JOINTS, start[0]):
        data.joint(name).qpos[0] = v
    mujoco.mj_forward(model, data)
    body = model.body("front_torso").id

    def phi():
        belly = -data.xmat[body].reshape(3, 3)[:, 2]
        return np.arctan2(belly[2], belly[1])

    actuators = [model.actuator(f"servo{j[1]}").id for j in JOINTS]
    addresses = [model.joint(j).qposadr[0] for j in JOINTS]
    prev, turned = phi(), 0.0
    for k in range(n):
        for a, adr, target in zip(actuators, addresses, shape[k]):
            data.ctrl[a] = (target - data.qpos[adr]) / dt
        mujoco.mj_step(model, data)
        now = phi()
        turned += (now - prev + np.pi) % (2 * np.pi) - np.pi
        prev = now
    return abs(np.degrees(turned)), exact


def test_mujoco_flies_the_papers_schedule_to_the_exact_flip():
    flip, exact = mujoco_flip(1e-5)
    assert abs(exact - 118.76) < 0.01, exact
    assert abs(flip - exact) < 0.05, (flip, exact)
    # First order in MuJoCo's step: twice the step, twice the error.
    coarse, _ = mujoco_flip(2e-5)
    assert 1.8 < (coarse - exact) / (flip - exact) < 2.2, (coarse, flip, exact)


def still_drop_stands(xml, roll_deg, contact_s=0.001, timestep=1e-4):
    """Drop the robot of `xml` still from a 2 m centre-of-mass height, rolled
    by `roll_deg`, on a ground of contact time constant `contact_s`, the
    servos holding; 1.0 s after the first contact, is it at rest, upright
    (both halves within 30°) and touching the ground with no torso half?"""
    xml = xml.replace('timestep="0.0002"', f'timestep="{timestep!r}"').replace(
        'integrator="implicitfast"/>',
        f'integrator="implicitfast" o_solref="{contact_s!r} 1"><flag override="enable"/></option>',
    )
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    mujoco.mju_axisAngle2Quat(data.qpos[3:7], np.array([1.0, 0, 0]), np.radians(roll_deg))
    mujoco.mj_forward(model, data)
    data.qpos[2] += 2.0 - data.subtree_com[model.body("front_torso").id][2]
    first = None
    while first is None or data.time < first + 1.0:
        mujoco.mj_step(model, data)
        if data.ncon and first is None:
            first = data.time
    ground = model.geom("ground").id
    touching = {model.body(model.geom_bodyid[c.geom2 if c.geom1 == ground else c.geom1]).name for c in data.contact[: data.ncon]}
    upright = all(data.xmat[model.body(b).id][8] > np.cos(np.radians(30)) for b in ("front_torso", "back_torso"))
    still = np.abs(data.qvel).max() < 0.05
    return still and upright and bool(touching) and not touching & {"front_torso", "back_torso"}


def test_on_a_stiff_ground_the_gear_stands_where_the_rigid_legs_fall():
    # studies/mujoco_gear: on a 1 ms contact the rigid legs fall from 0.5° of
    # roll; the default gear's sprung feet on their wide footprint stand.
    assert not still_drop_stands(catrobot.mjcf(stall_torque_nm=2.0), 5.0)
    assert still_drop_stands(catrobot.mjcf(stall_torque_nm=2.0, gear=True), 5.0)
