#!/usr/bin/env bash
# The main job on the embedded default (simulated data): installs what is
# missing, builds Release, simulates the default pick-and-place dataset
# (configs/sim/pick_place.yaml -> data/pick_place.h5), prints its summary
# and draws a few episodes into data/pick_place_plots/.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
build/teleintent simulate --config configs/sim/pick_place.yaml --out data/pick_place.h5
build/teleintent inspect data/pick_place.h5 --plot data/pick_place_plots --check-calibration
