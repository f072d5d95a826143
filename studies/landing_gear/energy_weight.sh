#!/usr/bin/env bash
# How close the default run on the geared robot comes to the best table's
# energy when the energy weighs more: `train --envs 2 --model models/gear.toml
# --seed S --still-weight W --energy-weight-end X`, seeds 1-10, each exact
# drop landed for 1.0 s at 1 and 2 N m on rapier's 30 and 300 Hz contacts,
# servos holding. One table row a run, printed as it finishes.
# Run from the repository's root:
#   bash studies/landing_gear/energy_weight.sh W X [SEED ...]
# MODEL=none trains the rigid legs of docs/model.md instead of the gear.
set -euo pipefail
w=$1
x=$2
shift 2
seeds=("$@")
[ ${#seeds[@]} -gt 0 ] || seeds=(1 2 3 4 5 6 7 8 9 10)
cargo build --release -p train -p policies >&2
out=$(mktemp -d)
model=(--model "${MODEL:-models/gear.toml}")
[ "${MODEL:-}" != none ] || model=()
echo "| still weight | energy weight end | seed | training wall s | tilts F / B ° | E flight J | on feet at 1 / 2 N m, 30 Hz | at 1 / 2 N m, 300 Hz |"
echo "|---|---|---|---|---|---|---|---|"
for seed in "${seeds[@]}"; do
  run="$out/seed$seed"
  ./target/release/train --envs 2 "${model[@]}" --seed "$seed" \
    --still-weight "$w" --energy-weight-end "$x" --out "$run" > "$run.log" 2>&1
  wall=$(grep -o 'in [0-9.]* s of wall time' "$run/report.md" | grep -o '[0-9.]*')
  for t in 1 2; do
    for hz in 30 300; do
      ./target/release/policies eval --policy "$run" --landing rapier --landing-time 1.0 \
        --landing-stall-torque "$t" --landing-contact-hz "$hz" --json > "$run.$t.$hz.json"
    done
  done
  echo "| $w | $x | $seed | $wall | $(python3 - "$run" <<'PY'
import json, sys
run = sys.argv[1]
d = {(t, hz): json.load(open(f"{run}.{t}.{hz}.json")) for t in (1, 2) for hz in (30, 300)}
a = d[(1, 30)]
yes = lambda t, hz: "**yes**" if d[(t, hz)]["landing"]["on_feet"] else "no"
print(f'{a["tilt_front_deg"]:.2f} / {a["tilt_back_deg"]:.2f} | {a["energy_j"]:.3f} | {yes(1, 30)} / {yes(2, 30)} | {yes(1, 300)} / {yes(2, 300)} |')
PY
)"
done
