#!/usr/bin/env bash
# The default run on the geared robot, seeds 1 to 10: each seed trained with
# `train --envs 2 --model models/gear.toml --seed S`, then its exact drop
# landed in rapier for 1.0 s at 1 and 2 N m, servos holding. Flags after the
# script's name go to `train`; RUNS names the folder that keeps the runs
# (default: a new temporary one, named on stderr); SEEDS the seeds (default
# 1 to 10).
# Run from the repository's root:
#   bash studies/landing_gear/default_run_seeds.sh [TRAIN FLAGS]
set -euo pipefail
cargo build --release -p train -p policies >&2
out=${RUNS:-$(mktemp -d)}
mkdir -p "$out"
echo "runs in $out" >&2
echo "| seed | training wall s | flip ° | tilts F / B ° | E flight J | 1 N m: on feet, rest tilts ° | 2 N m |"
echo "|---|---|---|---|---|---|---|"
read -ra seeds <<< "${SEEDS:-1 2 3 4 5 6 7 8 9 10}"
for seed in "${seeds[@]}"; do
    run="$out/seed$seed"
    ./target/release/train --envs 2 --model models/gear.toml --seed "$seed" "$@" --out "$run" > "$run.log" 2>&1
    wall=$(grep -o 'in [0-9.]* s of wall time' "$run/report.md" | grep -o '[0-9.]*')
    row="| $seed | $wall"
    for t in 1 2; do
        ./target/release/policies eval --policy "$run" --landing rapier --landing-time 1.0 \
            --landing-stall-torque "$t" --json > "$run.$t.json"
    done
    row="$row | $(python3 - "$run.1.json" "$run.2.json" <<'PY'
import json, sys
a, b = (json.load(open(p)) for p in sys.argv[1:])
def land(d):
    l = d["landing"]
    feet = "**yes**" if l["on_feet"] else "no"
    return f'{feet} ({l["rest_tilt_front_deg"]:.1f} / {l["rest_tilt_back_deg"]:.1f})'
print(f'{a["flip_deg"]:.1f} | {a["tilt_front_deg"]:.2f} / {a["tilt_back_deg"]:.2f} | {a["energy_j"]:.3f} | {land(a)} | {land(b)} |')
PY
)"
    echo "$row"
done
