"""The still drops of studies/touchdown_envelope, landed in MuJoCo from the
exported MJCF (catrobot.mjcf()), beside rapier's verdicts.

The robot is released still from a centre-of-mass height of 2 m, legs out,
waist straight, tilted in roll (about x) or pitch (about y), and falls onto
the ground; the servos hold q = 0 with the landing's PD and stall torque
(the MJCF's position actuators). 1.0 s after the first contact the verdict
is the landing's own (env/src/landing.rs, LandingReport::on_feet): at rest
(every massive body under 0.05 m/s, and its spin times 0.1 m under it),
both halves within 30 degrees of upright, resting on a leg and on no torso
half.

    cargo run --release -p studies --bin touchdown_states > studies/mujoco_landing/touchdown_states.json
    python studies/mujoco_landing/run.py > studies/mujoco_landing/output.md

(in the venv of .ci/run, which has catrobot and mujoco). The first command
writes the robust policy's touch-downs that the last table lands.
"""

import sys
import time
from pathlib import Path

import mujoco
import numpy as np

import catrobot

JOINTS = ["q2", "q3", "q5", "q7", "q9"]
MASSIVE = ["front_torso", "back_torso", "fore_legs", "hind_legs"]
TILTS = [0, 0.1, 0.5, 2, 5]
TORQUES = [1.0, 2.0]
LANDING_S = 1.0


def model_with(stall_torque_nm, timestep, contact_s=None, mjcf=None):
    """The robot of `mjcf` (default: `catrobot.mjcf` at this stall torque) at
    MuJoCo step `timestep`, every contact's time constant `contact_s` when given."""
    xml = mjcf or catrobot.mjcf(stall_torque_nm=stall_torque_nm)
    xml = xml.replace('timestep="0.0002"', f'timestep="{timestep!r}"')
    if contact_s is not None:
        # Every contact's time constant overridden (MuJoCo's default: 20 ms).
        xml = xml.replace(
            'integrator="implicitfast"/>',
            f'integrator="implicitfast" o_solref="{contact_s!r} 1"><flag override="enable"/></option>',
        )
    return mujoco.MjModel.from_xml_string(xml)


def land(model, data, seconds):
    """Step until `seconds` after the first contact (or, with `seconds` from
    now, counting from now when the robot already touches); return the
    landing's verdict, its rest tilts, and the peak ground force, N."""
    ground = model.geom("ground").id
    bodies = {name: model.body(name).id for name in MASSIVE}
    first = data.time if data.ncon else None
    peak = 0.0
    force = np.zeros(6)
    while first is None or data.time < first + seconds:
        mujoco.mj_step(model, data)
        if data.ncon and first is None:
            first = data.time
        total = 0.0
        for i in range(data.ncon):
            mujoco.mj_contactForce(model, data, i, force)
            total += abs(force[0])
        peak = max(peak, total)
        if data.time > 5.0:
            break
    touching = set()
    for i in range(data.ncon):
        c = data.contact[i]
        other = c.geom2 if c.geom1 == ground else c.geom1
        touching.add(model.body(model.geom_bodyid[other]).name)
    vel = np.zeros(6)
    at_rest = True
    for b in bodies.values():
        mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_BODY, b, vel, 0)
        at_rest &= np.linalg.norm(vel[3:]) < 0.05 and 0.1 * np.linalg.norm(vel[:3]) < 0.05
    tilt = lambda name: np.degrees(np.arccos(np.clip(-data.xmat[bodies[name]].reshape(3, 3)[:, 2] @ [0, 0, -1], -1, 1)))
    tf, tb = tilt("front_torso"), tilt("back_torso")
    on_feet = (
        at_rest
        and tf <= 30
        and tb <= 30
        and bool(touching & {"fore_legs", "hind_legs"})
        and not touching & {"front_torso", "back_torso"}
    )
    if on_feet:
        verdict = "**on feet**"
    elif not at_rest:
        verdict = "still moving"
    elif max(tf, tb) <= 30:
        verdict = "on a torso"
    else:
        verdict = "fallen"
    return verdict, (tf, tb), peak


def drop(axis, tilt_deg, stall_torque_nm, timestep=2e-4, contact_s=None):
    model = model_with(stall_torque_nm, timestep, contact_s)
    data = mujoco.MjData(model)
    quat = np.zeros(4)
    mujoco.mju_axisAngle2Quat(quat, np.eye(3)[0 if axis == "roll" else 1], np.radians(tilt_deg))
    data.qpos[3:7] = quat
    mujoco.mj_forward(model, data)
    root = model.body("front_torso").id
    data.qpos[2] += 2.0 - data.subtree_com[root][2]
    mujoco.mj_forward(model, data)
    verdict, (tf, tb), peak = land(model, data, LANDING_S)
    return f"{verdict} ({tf:.0f}° / {tb:.0f}°)", peak


def rapier_verdicts():
    """rapier's verdicts for the same still drops, from studies/touchdown_envelope."""
    out = {}
    text = (Path(__file__).parent.parent / "touchdown_envelope" / "output.md").read_text()
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip("|").split("|")]
        if len(cells) == 8 and cells[1] == "still" and cells[0] in ("roll", "pitch"):
            out[(cells[0], float(cells[3]))] = (cells[6], cells[7])
    return out


def hand_over(model, release):
    """MuJoCo data of `model` in a touch-down's exact state (an entry of a
    touchdown_states.json), the servos set to hold its angles."""
    data = mujoco.MjData(model)
    rot = np.array(release["rotation"])
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, rot.flatten())
    data.qpos[0:3] = release["origin_m"]
    data.qpos[3:7] = quat
    data.qvel[0:3] = release["origin_velocity_m_s"]
    data.qvel[3:6] = rot.T @ np.array(release["angular_velocity_rad_s"])  # body axes
    for k, name in enumerate(JOINTS):
        joint = model.joint(name)
        data.qpos[joint.qposadr[0]] = release["joints_rad"][k]
        data.qvel[joint.dofadr[0]] = release["joint_rates_rad_s"][k]
        data.ctrl[model.actuator(f"servo{name[1]}").id] = release["joints_rad"][k]
    mujoco.mj_forward(model, data)
    return data


def robust(stall_torque_nm, timestep, contact_s, release):
    """One of the robust policy's touch-downs (touchdown_states.json), handed
    to MuJoCo with its exact state and landed for 1.0 s, the servos holding
    the touch-down angles. Returns whether it ends on its feet."""
    model = model_with(stall_torque_nm, timestep, contact_s, release["mjcf"][f"{stall_torque_nm:g}"])
    return land(model, hand_over(model, release), LANDING_S)[0] == "**on feet**"


def robust_table():
    """The 200 touch-downs, in MuJoCo at three contact stiffnesses, beside rapier."""
    import json

    path = Path(__file__).parent / "touchdown_states.json"
    releases = json.loads(path.read_text())["releases"]
    n = len(releases)
    print(f"\nThe committed robust policy's {n} touch-downs (`touchdown_states.json`), handed to")
    print("MuJoCo with the exact state and landed for 1.0 s, the servos holding, on its feet:\n")
    print("| engine, contact | 1 N·m | 2 N·m |")
    print("|---|---|---|")
    rapier = [sum(r["rapier"][k]["on_feet"] for r in releases) for k in (0, 1)]
    print(f"| rapier, 16 substeps, friction 0.8 | {100 * rapier[0] / n:.1f} % | {100 * rapier[1] / n:.1f} % |")
    for contact_s, timestep, label in ((None, 2e-4, "default (20 ms)"), (0.004, 1e-4, "4 ms"), (0.001, 1e-4, "1 ms")):
        rates = [sum(robust(t, timestep, contact_s, r) for r in releases) for t in TORQUES]
        print(f"| MuJoCo, {label} | {100 * rates[0] / n:.1f} % | {100 * rates[1] / n:.1f} % |", flush=True)


def main():
    t0 = time.time()
    rapier = rapier_verdicts()
    print("# Still drops in MuJoCo beside rapier\n")
    print(
        f"`python studies/mujoco_landing/run.py` (MuJoCo {mujoco.__version__}, "
        "the MJCF of `catrobot.mjcf()`: 52 g yokes, friction 0.8, MuJoCo's default "
        "soft contact (solref 0.02 1, solimp 0.9 0.95 0.001), `implicitfast`, a 0.2 ms step, "
        "elliptic friction cones off (pyramidal, the default)). The robot is dropped still "
        "from a 2 m centre-of-mass height, legs out, waist straight; the servos hold.\n"
    )
    print("| axis | release tilt, ° | MuJoCo 1 N·m | MuJoCo 2 N·m | peak force at 2 N·m, N | rapier 1 N·m | rapier 2 N·m |")
    print("|---|---|---|---|---|---|---|")
    for axis in ("roll", "pitch"):
        for tilt in TILTS:
            (v1, _), (v2, peak) = (drop(axis, tilt, t) for t in TORQUES)
            r1, r2 = rapier.get((axis, float(tilt)), ("", ""))
            print(f"| {axis} | {tilt} | {v1} | {v2} | {peak:.0f} | {r1} | {r2} |", flush=True)
    print("\nStep sensitivity, roll drops at 2 N·m:\n")
    print("| MuJoCo step | " + " | ".join(f"{t}°" for t in TILTS) + " |")
    print("|---|" + "---|" * len(TILTS))
    for timestep in (4e-4, 1e-4):
        row = [drop("roll", t, 2.0, timestep)[0] for t in TILTS]
        print(f"| {timestep * 1e3:g} ms | " + " | ".join(row) + " |", flush=True)
    print("\nContact stiffness, roll drops at 2 N·m: every contact's time constant")
    print("overridden (`o_solref`; MuJoCo's default is 20 ms), a 0.1 ms step:\n")
    print("| contact time constant | " + " | ".join(f"{t}°" for t in TILTS) + " | peak force at 0°, N |")
    print("|---|" + "---|" * (len(TILTS) + 1))
    for contact_s in (0.02, 0.008, 0.004, 0.002, 0.001, 0.0005):
        runs = [drop("roll", t, 2.0, 1e-4, contact_s) for t in TILTS]
        row = [v for v, _ in runs]
        print(f"| {contact_s * 1e3:g} ms | " + " | ".join(row) + f" | {runs[0][1]:.0f} |", flush=True)
    robust_table()
    print(f"\nWall time: {time.time() - t0:.1f} s.")


if __name__ == "__main__":
    main()
