#!/bin/bash
# How long `reproduce` takes to resume (docs/reproduce.md, "Resuming"):
# 3 interleaved rounds of (a) removing train_autoencoder's record, so that
# it and the stages that read it run again, against (b) removing the records
# of it and of every stage listed after it, what the rule before bbfe6f2
# reran. One line per run on stdout: seconds and stages run.
#   build/teleintent reproduce --profile quick --out /tmp/qres   # once, a complete report
#   scripts/bench_resume.sh [/tmp/qres]
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-/tmp/qres}
[ -d "$OUT/stages" ] || { echo "bench_resume: $OUT/stages: missing (run the quick profile with --out $OUT first)" >&2; exit 2; }
LATER=(train_autoencoder train_lstm_mdn eval_grasp train_lstm_mdn_hand_only eval_grasp_hand_only
       sweep_feature_selection sweep_recipe simulate_zoo eval_target_zoo train_beta_lstm_shipped
       train_blended_mlp_shipped eval_target_shipped simulate_zoo_test eval_target_shipped_zoo assist)
run() {  # $1: label, $2: round
  local log="$OUT/bench_resume_$1_$2.log" s e
  s=$(date +%s%N)
  build/teleintent reproduce --profile quick --out "$OUT" >"$log" 2>&1
  e=$(date +%s%N)
  printf 'round %s %-10s %6.1f s, %s stages run\n' "$2" "$1" "$(( (e - s) / 1000000 ))e-3" "$(grep -c ' done$' "$log")"
}
for r in 1 2 3; do
  rm -f "$OUT/stages/train_autoencoder.json"
  run inputs "$r"
  for st in "${LATER[@]}"; do rm -f "$OUT/stages/$st.json"; done
  run all_later "$r"
done
