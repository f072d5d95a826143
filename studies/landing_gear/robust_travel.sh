#!/usr/bin/env bash
# The geared robust policy's first N robust releases (default 200) landed on
# the default gear with its travel set to 5-10 cm, at 1 and 2 N m, on rapier's
# 30 and 300 Hz contacts, 1.0 s, servos holding. The travel moves the feet
# (they rest on their stops at the travel beyond the legs' tips), so the
# flight changes a little with it; the flight success is given beside.
# A landing that rapier blows up counts as a fall; the cell says how many.
# Run from the repository's root: bash studies/landing_gear/robust_travel.sh [N]
set -euo pipefail
n=${1:-200}
cargo build --release -p policies
out=$(mktemp -d)
echo "| travel | flight success | on feet, 1 / 2 N m, 30 Hz | on feet, 1 / 2 N m, 300 Hz |"
echo "|---|---|---|---|"
for travel in 0.05 0.06 0.07 0.08 0.10; do
  sed "s/^travel_m = .*/travel_m = $travel/" models/gear.toml > "$out/gear.toml"
  for t in 1 2; do
    for hz in 30 300; do
      ./target/release/policies eval --policy results/train_robust_gear/policy \
        --model "$out/gear.toml" --preset robust --episodes "$n" --seed 12345 \
        --landing rapier --landing-time 1.0 --landing-stall-torque "$t" \
        --landing-contact-hz "$hz" --json > "$out/$travel.$t.$hz.json" 2> "$out/err" ||
        { cat "$out/err" >&2; exit 1; }
    done
  done
  python3 - "$out" "$travel" <<'PY'
import json, sys
out, travel = sys.argv[1:]
d = {(t, hz): json.load(open(f"{out}/{travel}.{t}.{hz}.json")) for t in (1, 2) for hz in (30, 300)}
def rate(t, hz):
    e = d[(t, hz)]
    n = e["landing"]["failures"]["diverged"]
    return f'{100 * e["landing"]["on_feet_rate"]:.1f} %' + (f" ({n} diverged)" if n else "")
print(f'| {100 * float(travel):g} cm | {100 * d[(1, 30)]["flight_success_rate"]:.1f} % '
      f'| {rate(1, 30)} / {rate(2, 30)} | {rate(1, 300)} / {rate(2, 300)} |')
PY
done
