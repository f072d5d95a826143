#!/bin/bash
# The contact-model study of docs/landing.md, from the repository root:
# bash studies/contact_study/run.sh (about 4 min on 2 cores).
set -euo pipefail
cd "$(dirname "$0")/../.."
cargo build -q --release -p policies
P=target/release/policies
out=studies/contact_study/output.tsv
printf "stall_torque_nm\tsubsteps\tfriction\trobust policy: on_feet_rate at_rest_rate\tland table: on_feet rest_tilt_front_deg rest_tilt_back_deg\n" > $out
for torque in 1 2; do
 for cfg in "16 0.8" "32 0.8" "64 0.8" "16 0.6" "16 1.0"; do
  set -- $cfg
  r=$($P eval --policy studies/robust_ppo_alone/policy --preset robust --episodes 200 --seed 12345 --landing rapier --landing-time 1.0 --landing-substeps $1 --landing-friction $2 --landing-stall-torque $torque --json 2>/dev/null | python3 -c "import json,sys; d=json.load(sys.stdin)['landing']; print(d['on_feet_rate'], d['at_rest_rate'])")
  t=$($P eval --policy table:results/optimize/land_0.1deg.csv --landing rapier --landing-time 1.0 --landing-substeps $1 --landing-friction $2 --landing-stall-torque $torque --json 2>/dev/null | python3 -c "import json,sys; d=json.load(sys.stdin)['landing']; print(d['on_feet'], round(d['rest_tilt_front_deg'],1), round(d['rest_tilt_back_deg'],1))")
  echo -e "$torque\t$1\t$2\t$r\t$t" | tee -a $out
 done
done
