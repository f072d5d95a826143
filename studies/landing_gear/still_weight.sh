#!/usr/bin/env bash
# What the landing on the gear needs of the default run's still term: the
# default run on the geared robot at --still-weight W (10 is the default) and
# the default energy weight, seeds 1-3, each exact drop landed for 1.0 s at 1
# and 2 N m on rapier's 30 and 300 Hz contacts, servos holding
# (energy_weight.sh runs and lands each).
# Run from the repository's root: bash studies/landing_gear/still_weight.sh
set -euo pipefail
here=studies/landing_gear
bash "$here/energy_weight.sh" 0 2.5 1 2 3
bash "$here/energy_weight.sh" 3 2.5 1 2 3 | tail -n +3
