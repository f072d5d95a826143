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

    python studies/mujoco_landing/run.py > studies/mujoco_landing/output.md

(in the venv of .ci/run, which has catrobot and mujoco).
"""

import re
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


def model_with(stall_torque_nm, timestep, contact_s=None):
    xml = catrobot.mjcf().replace('timestep="0.0002"', f'timestep="{timestep!r}"')
    if contact_s is not None:
        # Every contact's time constant overridden (MuJoCo's default: 20 ms).
        xml = xml.replace(
            'integrator="implicitfast"/>',
            f'integrator="implicitfast" o_solref="{contact_s!r} 1"><flag override="enable"/></option>',
        )
    gear = 0.607

    def limit(m):
        joint = m.group(2)
        tau = stall_torque_nm * (gear if joint in ("q2", "q3") else 1.0)
        return f'<position name="{m.group(1)}" joint="{joint}" kp="20.0" kv="0.3" forcerange="{-tau!r} {tau!r}"/>'

    xml = re.sub(r'<position name="(servo\d)" joint="(q\d)"[^/]*/>', limit, xml)
    return mujoco.MjModel.from_xml_string(xml)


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
    ground = model.geom("ground").id
    bodies = {name: model.body(name).id for name in MASSIVE}
    first = None
    peak = 0.0
    force = np.zeros(6)
    while first is None or data.time < first + LANDING_S:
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
    for name, b in bodies.items():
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
    print(f"\nWall time: {time.time() - t0:.1f} s.")


if __name__ == "__main__":
    main()
