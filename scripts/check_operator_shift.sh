#!/usr/bin/env bash
# Scores trained target runs on pick-and-place data from operators the models
# were not trained on: three parameter shifts of the default simulated
# operator (slower with more hesitation, faster and straighter, noisier with a
# longer delay and wider detours), each 467 episodes at seed 11. A proxy until
# the operator zoo of issue 15 exists; the numbers in docs/models.md come
# from it.
#   scripts/check_operator_shift.sh [RUNS_DIR]   (default experiments/runs: newest beta_lstm and blended_mlp)
set -euo pipefail
cd "$(dirname "$0")/.."
runs=${1:-experiments/runs}
bin=build/teleintent
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
newest() { find "$runs" -maxdepth 1 -type d -name "$1-*" -exec test -f '{}/best.pt' ';' -print | sort | tail -n 1; }
lstm=$(newest beta_lstm)
blended=$(newest blended_mlp)
[[ -n $lstm && -n $blended ]] || { echo "check_operator_shift: no trained beta_lstm/blended_mlp runs in $runs" >&2; exit 2; }
echo "runs: $lstm, $blended"
declare -A shift=(
  [slow]="--set sim.operator.duration_per_m=3.5 --set sim.operator.hesitation_prob=0.6 --set sim.operator.leg_duration_s=[2.5,6]"
  [fast]="--set sim.operator.duration_per_m=1.2 --set sim.operator.time_warp=1.0 --set sim.operator.leg_duration_s=[0.8,2.5]"
  [noisy]="--set sim.operator.noise_signal=0.3 --set sim.operator.delay_s=0.25 --set sim.operator.via_margin_mean=0.08"
)
for name in slow fast noisy; do
  # shellcheck disable=SC2086  # the overrides are fixed words above
  "$bin" simulate --config configs/sim/pick_place.yaml -q --seed 11 --threads 2 --set run_folder=false ${shift[$name]} \
    --out "$out/$name.h5" > /dev/null
  echo "== operator shift: $name"
  "$bin" eval --config configs/eval/pick_place.yaml --threads 2 --set runs_dir="$out" --set eval.plots=false \
    --set eval.file="$out/$name.h5" --set eval.lstm_run="$lstm" --set eval.blended_run="$blended" | grep -E 'correct|points' 
done
