"""The robust gear policy's first 200 touch-downs in MuJoCo, on its feet
against the release's drop height, beside rapier's verdicts on the same
releases (an `eval --csv` of the same releases gives the heights and
rapier's verdicts).

    python studies/mujoco_gear/by_height.py studies/landing_gear/robust_falls/2nm_30hz.csv studies/landing_gear/robust_falls/2nm_300hz.csv > studies/mujoco_gear/by_height.md

(in the venv of .ci/run; run from the repository's root).
"""

import csv
import json
import sys
from multiprocessing import Pool
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from run import handed_over, label  # noqa: E402

STALL_NM = 2.0
GROUNDS = ((0.004, 1e-4), (0.001, 1e-4))
EDGES = [1.2, 1.8, 2.4, 3.0001]


def main():
    rapier = {}
    for path in sys.argv[1:]:
        with open(path, newline="") as f:
            rapier[Path(path).stem] = list(csv.DictReader(f))
    states = json.loads((Path(__file__).resolve().parent / "touchdown_states.json").read_text())
    releases = states["releases"]
    n = len(releases)
    first = next(iter(rapier.values()))
    height = [float(first[r["release"]]["drop_height_m"]) for r in releases]
    with Pool() as pool:
        mujoco = {
            c: pool.map(handed_over, [(r, STALL_NM, t, c) for r in releases]) for c, t in GROUNDS
        }
    cols = [f"rapier {name}" for name in rapier] + [f"MuJoCo {label(c)}" for c, _ in GROUNDS]
    print(f"On its feet at {STALL_NM:g} N·m, the first {n} robust releases, by drop height:\n")
    print("| drop height, m | releases | " + " | ".join(cols) + " |")
    print("|---|---|" + "---|" * len(cols))
    for lo, hi in zip(EDGES, EDGES[1:]):
        idx = [i for i in range(n) if lo <= height[i] < hi]
        cells = []
        for rows in rapier.values():
            cells.append(sum(rows[releases[i]["release"]]["on_feet"] == "true" for i in idx))
        for c, _ in GROUNDS:
            cells.append(sum(mujoco[c][i] for i in idx))
        pct = " | ".join(f"{100 * k / len(idx):.1f} %" for k in cells)
        print(f"| {lo:g}–{min(hi, 3.0):g} | {len(idx)} | {pct} |")


if __name__ == "__main__":
    main()
