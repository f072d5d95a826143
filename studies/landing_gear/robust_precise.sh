#!/usr/bin/env bash
# Does a sharper precise term make the geared robust policy aim better? The
# robust recipe on the gear at --precise-scale S (10 in the recipe), seed 1 (or SEED),
# then its 1000 robust releases landed as robust_falls.sh lands the committed
# one, and the on-feet rate against the touch-down tilt.
# Run from the repository's root: bash studies/landing_gear/robust_precise.sh S [RUN]
# (RUN: a folder the training has already written, to land it again; SEED=N
# trains seed N instead of 1.)
set -euo pipefail
s=$1
run=${2:-}
cargo build --release -p train -p policies >&2
if [ -z "$run" ]; then
  run=$(mktemp -d)/robust_gear_ps$s
  ./target/release/train --preset robust --model models/gear.toml --precise-scale "$s" \
    --seed "${SEED:-1}" --out "$run" > "$run.log" 2>&1
fi
grep -o 'in [0-9.]* s of wall time' "$run/report.md"
csv=$(mktemp -d)
for hz in 30 300; do
  for t in 1 2; do
    ./target/release/policies eval --policy "$run" \
      --model models/gear.toml --preset robust --episodes 1000 --seed 12345 \
      --landing rapier --landing-time 1.0 --landing-stall-torque "$t" --landing-contact-hz "$hz" \
      --csv "$csv/${t}nm_${hz}hz.csv" --json > "$csv/${t}nm_${hz}hz.json"
  done
done
python3 - "$csv/1nm_30hz.json" <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
print(f"flight success {100 * d['flight_success_rate']:.1f} %, mean E {d['energy_j']['mean']:.3f} J")
PY
python3 studies/landing_gear/robust_falls.py "$csv"/{1nm_30hz,2nm_30hz,1nm_300hz,2nm_300hz}.csv
