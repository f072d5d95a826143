#!/usr/bin/env bash
# Where the geared robust policy falls: its 1000 robust releases landed on
# the default gear for 1.0 s at 1 and 2 N m, on rapier's 30 Hz contact and on
# a 300 Hz one, servos holding, one CSV row per release; then the on-feet rate
# against the touch-down tilt, the drop height and the release spin.
# Run from the repository's root: bash studies/landing_gear/robust_falls.sh
set -euo pipefail
cargo build --release -p policies
here=studies/landing_gear
for hz in 30 300; do
  for t in 1 2; do
    ./target/release/policies eval --policy results/train_robust_gear/policy \
      --model models/gear.toml --preset robust --episodes 1000 --seed 12345 \
      --landing rapier --landing-time 1.0 --landing-stall-torque "$t" --landing-contact-hz "$hz" \
      --csv "$here/robust_falls/${t}nm_${hz}hz.csv" --json > /dev/null
  done
done
python3 "$here/robust_falls.py" "$here"/robust_falls/{1nm_30hz,2nm_30hz,1nm_300hz,2nm_300hz}.csv
