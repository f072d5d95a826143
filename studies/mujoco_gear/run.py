"""The landing gear in a second engine: the geared robot's MJCF
(catrobot.mjcf(gear=True)) dropped and landed in MuJoCo, beside rapier's
verdicts of studies/landing_gear, and the robust gear policy's touch-downs
handed over with their exact state.

    cargo run --release -p studies --bin touchdown_states -- results/train_robust_gear/policy models/gear.toml > studies/mujoco_gear/touchdown_states.json
    python studies/mujoco_gear/run.py > studies/mujoco_gear/output.md

(in the venv of .ci/run, which has catrobot and mujoco).

A drop releases the robot still, belly down, legs out, waist straight, its
centre of mass 2 m up, tilted in roll (about x) or pitch (about y); the
servos hold q = 0 with the landing's PD and stall torque. 1.0 s after the
first contact the verdict is the landing's own (env/src/landing.rs,
LandingReport::on_feet): at rest (every body under 0.05 m/s, and its spin
times 0.1 m under it), both halves within 30 degrees of upright, resting on
a leg (its legs, crossbar or feet) and on no torso half.
"""

import importlib.util
import json
import re
import sys
import time
from multiprocessing import Pool
from pathlib import Path

import mujoco
import numpy as np

import catrobot


def _mujoco_landing_run():
    """studies/mujoco_landing/run.py, whose hand-over of a touch-down state
    this study shares (both files are named run.py, so it is loaded by path)."""
    path = Path(__file__).resolve().parents[1] / "mujoco_landing" / "run.py"
    spec = importlib.util.spec_from_file_location("mujoco_landing_run", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


hand_over = _mujoco_landing_run().hand_over

TILTS = list(range(16))
TORQUES = [1.0, 2.0]
LANDING_S = 1.0
CONTACTS_S = [None, 0.008, 0.004, 0.002, 0.001, 0.0005]


def model_with(stall_torque_nm, timestep, contact_s=None, gear=True, mjcf=None):
    """The robot at MuJoCo step `timestep`, every contact's time constant
    `contact_s` (s) when given (MuJoCo's default: 20 ms)."""
    xml = mjcf or catrobot.mjcf(stall_torque_nm=stall_torque_nm, gear=gear)
    xml = xml.replace('timestep="0.0002"', f'timestep="{timestep!r}"')
    if contact_s is not None:
        xml = xml.replace(
            'integrator="implicitfast"/>',
            f'integrator="implicitfast" o_solref="{contact_s!r} 1"><flag override="enable"/></option>',
        )
    return mujoco.MjModel.from_xml_string(xml)


def owner(model, geom):
    """The robot part a geom belongs to: a foot or crossbar is its legs'."""
    name = model.body(model.geom_bodyid[geom]).name
    return "fore_legs" if name.startswith("fore_legs") else "hind_legs" if name.startswith("hind_legs") else name


def land(model, data, seconds):
    """Step to `seconds` after the first contact (counting from now when the
    robot already touches). Returns the verdict, the rest tilts (°), the
    peak ground force averaged over 5 ms (N), the largest foot stroke (m)
    and whether the robot left the ground again after touching it."""
    ground = model.geom("ground").id
    slides = [model.jnt_qposadr[j] for j in range(model.njnt) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_SLIDE]
    window = max(1, int(round(0.005 / model.opt.timestep)))
    forces, peak, stroke, bounced = [], 0.0, 0.0, False
    first = data.time if data.ncon else None
    force = np.zeros(6)
    while first is None or data.time < first + seconds:
        mujoco.mj_step(model, data)
        if data.ncon and first is None:
            first = data.time
        if first is None:
            continue
        bounced |= data.ncon == 0
        total = 0.0
        for i in range(data.ncon):
            mujoco.mj_contactForce(model, data, i, force)
            total += abs(force[0])
        forces.append(total)
        if len(forces) >= window:
            peak = max(peak, sum(forces[-window:]) / window)
        if slides:
            stroke = max(stroke, data.qpos[slides].max())
        if data.time > 6.0:
            break
    touching = {owner(model, c.geom2 if c.geom1 == ground else c.geom1) for c in data.contact[: data.ncon]}
    vel = np.zeros(6)
    at_rest = True
    for b in range(1, model.nbody):
        if model.body_mass[b] < 0.01:
            continue  # the flight's massless yokes stand in at 1e-7 kg
        mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_BODY, b, vel, 0)
        at_rest &= np.linalg.norm(vel[3:]) < 0.05 and 0.1 * np.linalg.norm(vel[:3]) < 0.05
    up = lambda name: np.degrees(np.arccos(np.clip(data.xmat[model.body(name).id].reshape(3, 3)[2, 2], -1, 1)))
    tilts = (up("front_torso"), up("back_torso"))
    on_feet = (
        at_rest
        and max(tilts) <= 30
        and bool(touching & {"fore_legs", "hind_legs"})
        and not touching & {"front_torso", "back_torso"}
    )
    verdict = "on feet" if on_feet else "still moving" if not at_rest else "fallen"
    return verdict, tilts, peak, stroke, bounced


def with_spring(xml, spring_n_per_m, damping_ns_per_m, preload_n=20.0):
    """The geared MJCF with every foot's spring rate and damping replaced."""
    return re.sub(
        r'stiffness="[^"]*" springref="[^"]*" damping="[^"]*"',
        f'stiffness="{spring_n_per_m!r}" springref="{-preload_n / spring_n_per_m!r}" damping="{damping_ns_per_m!r}"',
        xml,
    )


def drop(args):
    """One still drop: (axis, tilt °, stall torque N·m, step s, contact s,
    gear, and optionally (spring N/m, damping N s/m) for the feet)."""
    axis, tilt_deg, stall, timestep, contact_s, gear = args[:6]
    xml = None
    if len(args) > 6:
        xml = with_spring(catrobot.mjcf(stall_torque_nm=stall, gear=True), *args[6])
    model = model_with(stall, timestep, contact_s, gear, mjcf=xml)
    data = mujoco.MjData(model)
    quat = np.zeros(4)
    mujoco.mju_axisAngle2Quat(quat, np.eye(3)[0 if axis == "roll" else 1], np.radians(tilt_deg))
    data.qpos[3:7] = quat
    mujoco.mj_forward(model, data)
    data.qpos[2] += 2.0 - data.subtree_com[model.body("front_torso").id][2]
    mujoco.mj_forward(model, data)
    return land(model, data, LANDING_S)


def tolerance(verdicts):
    """The largest tilt up to which every tilt stands, and how many stand."""
    stand = [v[0] == "on feet" for v in verdicts]
    count = f"{sum(stand)}/{len(stand)}"
    if not stand[0]:
        return f"falls at 0° ({count})"
    upto = next((t - 1 for t, s in zip(TILTS, stand) if not s), None)
    return f"{upto}° ({count})" if upto is not None else f"≥ {TILTS[-1]}° ({count})"


def sweep(pool, stall, timestep, contact_s, gear, spring=None):
    """Roll and pitch tolerance, and the 3° roll drop's peak force, stroke, bounce."""
    extra = (spring,) if spring else ()
    jobs = [(axis, t, stall, timestep, contact_s, gear) + extra for axis in ("roll", "pitch") for t in TILTS]
    out = pool.map(drop, jobs)
    roll, pitch = out[: len(TILTS)], out[len(TILTS) :]
    _, _, peak, stroke, bounced = roll[3]
    return tolerance(roll), tolerance(pitch), peak / 1e3, stroke * 1e2, "yes" if bounced else "no"


def handed_over(args):
    """One robust touch-down handed to MuJoCo with its exact state; on its feet?"""
    release, stall, timestep, contact_s = args
    model = model_with(stall, timestep, contact_s, mjcf=release["mjcf"][f"{stall:g}"])
    return land(model, hand_over(model, release), LANDING_S)[0] == "on feet"


def label(contact_s):
    return "default (20 ms)" if contact_s is None else f"{contact_s * 1e3:g} ms"


def main():
    t0 = time.time()
    pool = Pool()
    head = "| case | roll tolerance | pitch tolerance | peak force at 3° roll, kN | stroke at 3°, cm | bounced |"
    rule = "|---|---|---|---|---|---|"
    print("# The landing gear in MuJoCo\n")
    print(
        f"`python studies/mujoco_gear/run.py` (MuJoCo {mujoco.__version__}, the MJCF of "
        "`catrobot.mjcf(gear=True)`: the default gear of `docs/model.md`, 52 g yokes, friction 0.8, "
        "`implicitfast`). Each row drops the robot still from a 2 m centre-of-mass height at "
        "0°, 1°, …, 15° of roll and of pitch, and lands it for 1.0 s, the servos holding. A tolerance "
        "is the largest tilt up to which every tilt stands, and how many of the 16 stand. The peak "
        "force is averaged over 5 ms, as in `studies/landing_gear`.\n"
    )
    print("## Stall torque, on a stiff ground (contact time constant 1 ms, a 0.1 ms step)\n")
    print(head + "\n" + rule)
    for gear in (True, False):
        for stall in TORQUES:
            row = sweep(pool, stall, 1e-4, 0.001, gear)
            print(f"| {'gear' if gear else 'rigid'}: {stall:g} N·m | " + " | ".join(f"{c:.2f}" if isinstance(c, float) else c for c in row) + " |", flush=True)
    print("\n## The MuJoCo step, 2 N·m\n")
    print(head + "\n" + rule)
    for timestep in (1e-4, 5e-5, 2.5e-5):
        row = sweep(pool, 2.0, timestep, 0.001, True)
        print(f"| gear: contact 1 ms, step {timestep * 1e3:g} ms | " + " | ".join(f"{c:.2f}" if isinstance(c, float) else c for c in row) + " |", flush=True)
    for timestep in (4e-4, 2e-4, 1e-4, 5e-5):
        row = sweep(pool, 2.0, timestep, None, True)
        print(f"| gear: default contact, step {timestep * 1e3:g} ms | " + " | ".join(f"{c:.2f}" if isinstance(c, float) else c for c in row) + " |", flush=True)
    print("\n## The contact's stiffness, 2 N·m, a 0.1 ms step\n")
    print("Every contact's time constant overridden (`o_solref`; MuJoCo's default is 20 ms).")
    print("rapier's contact at f Hz is a spring of time constant about 1/(2πf): 30 Hz is about")
    print("5 ms, 100 Hz 1.6 ms, 300 Hz 0.5 ms.\n")
    print(head + "\n" + rule)
    for contact_s in CONTACTS_S:
        for gear in (True, False):
            row = sweep(pool, 2.0, 1e-4, contact_s, gear)
            print(f"| {'gear' if gear else 'rigid'}: contact {label(contact_s)} | " + " | ".join(f"{c:.2f}" if isinstance(c, float) else c for c in row) + " |", flush=True)

    print("\n## Spring rate and damping, 2 N·m, a 0.1 ms step\n")
    print("The default gear with each foot's spring and damping replaced (20 N preload), on a")
    print("stiff ground (1 ms) and a softer one (4 ms).\n")
    print(head + "\n" + rule)
    for contact_s in (0.001, 0.004):
        for k in (2000.0, 3000.0, 4000.0, 8000.0, 16000.0):
            for c in (200.0, 300.0, 400.0):
                row = sweep(pool, 2.0, 1e-4, contact_s, True, (k, c))
                name = f"contact {label(contact_s)}: {k:g} N/m, {c:g} N·s/m"
                print(f"| {name} | " + " | ".join(f"{x:.2f}" if isinstance(x, float) else x for x in row) + " |", flush=True)

    path = Path(__file__).parent / "touchdown_states.json"
    releases = json.loads(path.read_text())["releases"]
    n = len(releases)
    print(f"\n## The robust gear policy's {n} touch-downs\n")
    print("`results/train_robust_gear/policy` flown to touch-down on the first 200 of")
    print("`eval --preset robust --seed 12345`'s releases (`touchdown_states.json`), each handed")
    print("to MuJoCo with its exact state and its own robot, and landed for 1.0 s, the servos")
    print("holding the touch-down angles. On its feet:\n")
    print("| engine, contact | 1 N·m | 2 N·m |\n|---|---|---|")
    rapier = [sum(r["rapier"][k]["on_feet"] for r in releases) for k in (0, 1)]
    print(f"| rapier, 16 substeps, friction 0.8 | {100 * rapier[0] / n:.1f} % | {100 * rapier[1] / n:.1f} % |")
    for contact_s, timestep in ((None, 5e-5), (0.004, 1e-4), (0.001, 1e-4)):
        rates = [sum(pool.map(handed_over, [(r, t, timestep, contact_s) for r in releases])) for t in TORQUES]
        print(f"| MuJoCo, {label(contact_s)} | {100 * rates[0] / n:.1f} % | {100 * rates[1] / n:.1f} % |", flush=True)
    print(f"\nWall time: {time.time() - t0:.1f} s.")


if __name__ == "__main__":
    sys.exit(main())
