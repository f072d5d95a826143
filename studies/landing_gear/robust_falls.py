"""The on-feet rate of `eval --csv` landings, binned by the touch-down tilt
(the worse half), the drop height and the release spin; one column a CSV.

    python3 studies/landing_gear/robust_falls.py A.csv [B.csv ...]
"""

import csv
import math
import sys


def load(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def worse_tilt(r):
    return max(float(r["tilt_front_deg"]), float(r["tilt_back_deg"]))


def spin(r):
    return math.sqrt(sum(float(r[f"spin_{a}_rad_s"]) ** 2 for a in "xyz"))


def table(title, key, edges, runs, names):
    print(f"\n| {title} | " + " | ".join(f"releases, on feet ({n})" for n in names) + " |")
    print("|---|" + "---|" * len(runs))
    for lo, hi in zip(edges, edges[1:]):
        cells = []
        for rows in runs:
            inside = [r for r in rows if lo <= key(r) < hi]
            rate = sum(r["on_feet"] == "true" for r in inside) / len(inside) if inside else float("nan")
            cells.append(f"{len(inside)}, {100 * rate:.1f} %")
        print(f"| {lo:g}–{hi:g} | " + " | ".join(cells) + " |")


def main():
    paths = sys.argv[1:]
    if not paths:
        sys.exit(__doc__)
    runs = [load(p) for p in paths]
    names = [p.rsplit("/", 1)[-1].removesuffix(".csv") for p in paths]
    for n, rows in zip(names, runs):
        rate = sum(r["on_feet"] == "true" for r in rows) / len(rows)
        print(f"{n}: {len(rows)} releases, on its feet on {100 * rate:.1f} %")
    table("worse touch-down tilt, °", worse_tilt, [0, 1, 2, 3, 5, 10, 180], runs, names)
    table("drop height, m", lambda r: float(r["drop_height_m"]), [1.2, 1.5, 1.8, 2.1, 2.4, 2.7, 3.0001], runs, names)
    table("release spin, rad/s", spin, [0, 0.25, 0.5, 0.75, 1.0001], runs, names)


if __name__ == "__main__":
    main()
