"""The default run on the geared robot, each seed's exact-drop touch-down
(a file DIR/seedS.json each) handed to MuJoCo with its exact state and landed
for 1.0 s, the servos holding, beside rapier's verdict on its 30 Hz contact.

    RUNS=R bash studies/landing_gear/default_run_seeds.sh   # trains seeds 1-10 (SEEDS=...), each in R/seedS
    for s in 1 2 3 4 5 6 7 8 9 10; do
        cargo run --release -p studies --bin touchdown_states -- R/seed$s models/gear.toml exact > DIR/seed$s.json
    done
    cd studies/mujoco_gear && python default_run.py DIR > OUT.md
"""

import json
import sys
from pathlib import Path

from run import TORQUES, handed_over, label


def main():
    folder = Path(sys.argv[1])
    grounds = ((None, 5e-5), (0.004, 1e-4), (0.001, 1e-4))
    print("The default run on the geared robot (`train --envs 2 --model models/gear.toml --seed S`),")
    print("each exact drop's touch-down handed to MuJoCo, landed for 1.0 s, servos holding;")
    print("on its feet at 1 / 2 N·m:\n")
    print("| seed | rapier 30 Hz | " + " | ".join(f"MuJoCo {label(c)}" for c, _ in grounds) + " |")
    print("|---|---|" + "---|" * len(grounds))
    yes = lambda b: "**yes**" if b else "no"
    seeds = sorted(int(p.stem[len("seed"):]) for p in folder.glob("seed*.json"))
    for seed in seeds:
        release = json.loads((folder / f"seed{seed}.json").read_text())["releases"][0]
        cells = [" / ".join(yes(v["on_feet"]) for v in release["rapier"])]
        for contact_s, timestep in grounds:
            cells.append(" / ".join(yes(handed_over((release, t, timestep, contact_s))) for t in TORQUES))
        print(f"| {seed} | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
